//! The optimizer a training step calls: Adam over flat buffers, with a
//! bfloat16 compute copy of the network in mixed precision.
//!
//! - [`flat`]: a model's trainable variables as views into one buffer.
//! - [`adam`]: Adam over that buffer, its moments saved in checkpoints.
//! - [`mixed`]: the bfloat16 copy that runs the passes.
//! - [`precision`]: the numeric formats a run trains in.

pub mod adam;
pub mod flat;
pub mod mixed;
pub mod precision;

pub use adam::Adam;
pub use flat::{Flat, Slot};
pub use mixed::Compute;
pub use precision::Precision;

use crate::model::{Model, Network};

/// Adam, and the network the passes run through.
#[derive(Debug)]
pub struct Optimizer {
    /// Adam over the master weights.
    pub adam: Adam,
    /// The bfloat16 copy, in mixed precision.
    pub compute: Option<Compute>,
}

impl Optimizer {
    /// Takes over `model`'s trainable variables (moved into flat buffers,
    /// values unchanged); `precision` says whether passes run in a
    /// bfloat16 copy.
    pub fn new(model: &Model, lr: f64, precision: Precision) -> Self {
        let adam = Adam::new(&model.vs, lr);
        let compute = (precision == Precision::Mixed).then(|| Compute::new(model, &adam));
        Self { adam, compute }
    }

    /// The network to run forward and backward: the bfloat16 copy in mixed
    /// precision, else `master` itself.
    pub fn network<'a>(&'a self, master: &'a Model) -> &'a Network {
        self.compute.as_ref().map_or(&master.net, |c| &c.model.net)
    }

    /// Clears every gradient.
    pub fn zero_grad(&mut self) {
        self.adam.zero_grad();
        if let Some(c) = self.compute.as_mut() {
            c.zero_grad();
        }
    }

    /// One update from the gradients of the last backward pass.
    pub fn step(&mut self) {
        if let Some(c) = &self.compute {
            c.push(&mut self.adam);
        }
        self.adam.step();
        self.weights_changed();
    }

    /// Call after the master weights were changed from outside (a
    /// checkpoint restored): the bfloat16 copy follows.
    pub fn weights_changed(&mut self) {
        if let Some(c) = self.compute.as_mut() {
            c.pull(&self.adam);
        }
    }
}
