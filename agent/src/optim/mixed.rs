//! Mixed precision on the CPU: the forward and backward passes in
//! bfloat16 (AMX and AVX-512-BF16 run it several times faster than fp32),
//! the weights Adam updates in fp32.
//!
//! What PyTorch's CPU autocast does per operation, done per step, because
//! tch's `autocast` is CUDA-only: a second copy of the network whose
//! convolution and linear weights (and linear biases) are bfloat16 views
//! into one buffer, refreshed from the fp32 master weights after every
//! update (one copy of the whole buffer), and whose gradients land in a
//! second bfloat16 buffer that is copied up into the master gradients
//! before the update. Batch norm stays in fp32 as under autocast: its
//! weights, biases and running statistics are the master's own tensors,
//! shared, so validation, checkpoints and driving use the fp32 network
//! and see the statistics training keeps. Whole-model bfloat16 (weights
//! and Adam's moments in bfloat16, `Precision::Bf16`) lost accuracy
//! because 2e-4-sized updates vanish in bfloat16 weights; here they do not.

use std::collections::BTreeMap;

use tch::{Kind, Tensor};

use super::adam::Adam;
use super::flat::{Flat, Slot};
use crate::model::Model;

/// The bfloat16 copy of a master model that training runs.
#[derive(Debug)]
pub struct Compute {
    /// The copy (its batch-norm tensors shared with the master's).
    pub model: Model,
    /// Its bfloat16 variables (the master's first `low_len` elements) and
    /// their gradients.
    low: Flat,
}

impl Compute {
    /// A copy of `master`, whose trainable variables `adam` holds flat.
    pub fn new(master: &Model, adam: &Adam) -> Self {
        let flat = &adam.flat;
        let model = Model::new(*master.net.config(), master.vs.device(), 0);
        let len = flat.low_len;
        let device = master.vs.device();
        let (low_slots, bn_slots): (Vec<Slot>, Vec<Slot>) =
            flat.slots.iter().cloned().partition(|s| s.offset < len);
        let mine: BTreeMap<String, Tensor> = model.vs.variables().into_iter().collect();
        let theirs: BTreeMap<String, Tensor> = master.vs.variables().into_iter().collect();
        // Buffers (running statistics) and batch-norm parameters: the
        // master's storage, so both networks see one value (set before
        // `adopt`, which keeps a variable's value).
        tch::no_grad(|| {
            for (k, t) in &mine {
                if !low_slots.iter().any(|s| &s.name == k) {
                    t.shallow_clone().set_data(&theirs[k]);
                }
            }
        });
        let owners = |slots: &[Slot]| -> Vec<Tensor> {
            slots
                .iter()
                .map(|s| mine[&s.name].shallow_clone())
                .collect()
        };
        let low = Flat {
            params: Tensor::zeros([len], (Kind::BFloat16, device)),
            grads: Tensor::zeros([len], (Kind::BFloat16, device)),
            low_len: len,
            slots: low_slots,
        };
        low.adopt(&owners(&low.slots));
        // Batch norm's gradients go straight into the master's buffer.
        let bn = Flat {
            params: flat.params.shallow_clone(),
            grads: flat.grads.shallow_clone(),
            low_len: 0,
            slots: bn_slots,
        };
        bn.adopt(&owners(&bn.slots));
        let mut c = Self { model, low };
        c.pull(adam);
        c
    }

    /// Refreshes the bfloat16 weights from the master's (after an update
    /// or a restore).
    pub fn pull(&mut self, adam: &Adam) {
        let len = self.low.low_len;
        tch::no_grad(|| {
            self.low.params.copy_(&adam.flat.params.narrow(0, 0, len));
        });
    }

    /// Clears the bfloat16 gradients (the master's are cleared by Adam).
    pub fn zero_grad(&mut self) {
        let _ = self.low.grads.zero_();
    }

    /// Adds nothing and loses nothing: copies the bfloat16 gradients into
    /// the master's fp32 gradients, ready for Adam.
    pub fn push(&self, adam: &mut Adam) {
        tch::no_grad(|| {
            adam.flat
                .grads
                .narrow(0, 0, self.low.low_len)
                .copy_(&self.low.grads);
        });
    }
}
