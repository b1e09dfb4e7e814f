//! Parameters in one flat buffer and their gradients in another.
//!
//! At the CPU profile's width a training step is made of small tensors:
//! clearing and updating ~130 of them one by one costs a dozen libtorch
//! calls each, which is what eager PyTorch's fused and `foreach`
//! optimizers avoid (tch has neither). Here every trainable variable of a
//! model becomes a view into one buffer and its gradient a view into
//! another (autograd accumulates into a gradient that exists in place), so
//! clearing the gradients is one call and the update a handful, whatever
//! the number of variables.

use std::collections::BTreeMap;

use tch::{Kind, Tensor, nn::VarStore};

/// Where one variable sits in the flat buffers.
#[derive(Debug, Clone)]
pub struct Slot {
    /// The variable's name in the var store.
    pub name: String,
    /// First element.
    pub offset: i64,
    /// Elements.
    pub numel: i64,
    /// The variable's shape.
    pub shape: Vec<i64>,
}

impl Slot {
    /// The slot's part of `flat` as a tensor of the variable's shape.
    ///
    /// 4-D (convolution) weights are laid out channels last — the layout
    /// oneDNN's convolutions run in — and seen through a permutation, so
    /// the shape is still (out, in, h, w); every flat buffer uses the same
    /// layout, so whole buffers can be copied between precisions.
    pub fn view(&self, flat: &Tensor) -> Tensor {
        let part = flat.narrow(0, self.offset, self.numel);
        match self.shape[..] {
            [o, i, h, w] => part.view([o, h, w, i]).permute([0, 3, 1, 2]),
            _ => part.view(self.shape.as_slice()),
        }
    }
}

/// The trainable variables of a var store, moved into one buffer.
#[derive(Debug)]
pub struct Flat {
    /// Every trainable variable, in buffer order: the ones a reduced-
    /// precision copy holds in that precision first (all but batch norm's),
    /// then batch norm's, each group by name.
    pub slots: Vec<Slot>,
    /// Elements in the first group.
    pub low_len: i64,
    /// The values.
    pub params: Tensor,
    /// The gradients.
    pub grads: Tensor,
}

/// Whether `name` is a batch-norm weight or bias: its layer keeps running
/// statistics.
fn is_batch_norm(name: &str, vars: &BTreeMap<String, Tensor>) -> bool {
    name.rsplit_once('.')
        .is_some_and(|(layer, _)| vars.contains_key(&format!("{layer}.running_mean")))
}

impl Flat {
    /// Moves the trainable variables of `vs` into one buffer (their values
    /// unchanged) and gives each a gradient inside a second one.
    pub fn new(vs: &VarStore) -> Self {
        let vars: BTreeMap<String, Tensor> = vs.variables().into_iter().collect();
        let trainable: Vec<(&String, &Tensor)> =
            vars.iter().filter(|(_, t)| t.requires_grad()).collect();
        let (bn, low): (Vec<_>, Vec<_>) = trainable
            .into_iter()
            .partition(|(k, _)| is_batch_norm(k, &vars));
        let mut slots = Vec::new();
        let mut offset = 0;
        for (name, t) in low.iter().chain(&bn) {
            let numel = t.numel() as i64;
            slots.push(Slot {
                name: (*name).clone(),
                offset,
                numel,
                shape: t.size(),
            });
            offset += numel;
        }
        let low_len = low.iter().map(|(_, t)| t.numel() as i64).sum();
        let device = vs.device();
        let kind = vars.values().next().map_or(Kind::Float, |t| t.kind());
        let params = Tensor::zeros([offset], (kind, device));
        let grads = Tensor::zeros([offset], (kind, device));
        let flat = Self {
            slots,
            low_len,
            params,
            grads,
        };
        let owners: Vec<Tensor> = flat
            .slots
            .iter()
            .map(|s| vars[&s.name].shallow_clone())
            .collect();
        flat.adopt(&owners);
        flat
    }

    /// Makes each of `owners` (the variables of `slots`, in order) a view
    /// into `params` with its gradient a view into `grads`, keeping its
    /// current value; the gradients start at zero.
    pub fn adopt(&self, owners: &[Tensor]) {
        define_grads(owners);
        tch::no_grad(|| {
            for (slot, var) in self.slots.iter().zip(owners) {
                let mut p = slot.view(&self.params);
                p.copy_(var);
                var.shallow_clone().set_data(&p);
                var.grad().set_data(&slot.view(&self.grads));
            }
        });
        let _ = self.grads.shallow_clone().zero_();
    }
}

/// Gives every variable of `vars` a (zero) gradient, so later backward
/// passes accumulate into a tensor that exists: one backward through a sum
/// that does not depend on any value.
fn define_grads(vars: &[Tensor]) {
    if vars.is_empty() {
        return;
    }
    let sums: Vec<Tensor> = vars.iter().map(|v| v.sum(Kind::Float)).collect();
    (Tensor::stack(&sums, 0).sum(Kind::Float) * 0.0).backward();
}
