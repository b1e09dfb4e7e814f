//! Adam (Kingma & Ba, PyTorch's defaults: β 0.9/0.999, ε 1e-8, no weight
//! decay) over a model's flat parameters ([`Flat`]). Kept here rather than
//! tch's because a resumable checkpoint must hold the moment estimates,
//! which tch's optimizer does not expose.

use std::collections::BTreeMap;

use tch::{Kind, Tensor, nn::VarStore};

use super::flat::Flat;

/// Adam's state over a model's flat parameters.
#[derive(Debug)]
pub struct Adam {
    /// Learning rate.
    pub lr: f64,
    /// Steps taken (for the bias correction).
    pub t: i64,
    /// The parameters and their gradients.
    pub flat: Flat,
    m: Tensor,
    v: Tensor,
    /// Scratch for the update's denominator.
    denom: Tensor,
}

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

impl Adam {
    /// Adam over the trainable variables of `vs` (which it moves into one
    /// buffer), fresh moments.
    pub fn new(vs: &VarStore, lr: f64) -> Self {
        let flat = Flat::new(vs);
        let m = flat.params.zeros_like();
        let v = flat.params.zeros_like();
        let denom = flat.params.zeros_like();
        Self {
            lr,
            t: 0,
            flat,
            m,
            v,
            denom,
        }
    }

    /// Clears the gradients.
    pub fn zero_grad(&mut self) {
        let _ = self.flat.grads.zero_();
    }

    /// One update from the current gradients, in eight in-place passes
    /// over the flat buffers and no temporary (each temporary of a few
    /// megabytes is fresh memory the kernel must fault in). The gradient
    /// buffer is scaled in place on the way, so it holds no gradient
    /// afterwards: the next step clears or overwrites it anyway.
    pub fn step(&mut self) {
        self.t += 1;
        let c1 = 1.0 - BETA1.powi(self.t as i32);
        let c2 = 1.0 - BETA2.powi(self.t as i32);
        // p -= lr/c1 · m / (sqrt(v/c2) + eps)
        //    = m / -(c1/(lr·sqrt c2) · (sqrt v + eps·sqrt c2))
        let root_c2 = c2.sqrt();
        let g = &mut self.flat.grads;
        tch::no_grad(|| {
            let _ = self.m.lerp_(g, 1.0 - BETA1);
            let _ = g.g_mul_scalar_((1.0 - BETA2).sqrt());
            let _ = self.v.g_mul_scalar_(BETA2).addcmul_(g, g);
            let _ = self.v.sqrt_out(&self.denom);
            let _ = self
                .denom
                .g_add_scalar_(EPS * root_c2)
                .g_mul_scalar_(-c1 / (self.lr * root_c2));
            let _ = self.flat.params.addcdiv_(&self.m, &self.denom);
        });
    }

    /// The moments as named tensors (one per variable, as they always were
    /// saved), for a checkpoint.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (prefix, flat) in [("adam.m.", &self.m), ("adam.v.", &self.v)] {
            for s in &self.flat.slots {
                out.push((format!("{prefix}{}", s.name), s.view(flat)));
            }
        }
        out.push(("adam.t".into(), Tensor::from(self.t)));
        out
    }

    /// Restores the moments from a checkpoint's named tensors.
    pub fn load_state(&mut self, named: &BTreeMap<String, Tensor>) -> Result<(), String> {
        for (prefix, flat) in [("adam.m.", &self.m), ("adam.v.", &self.v)] {
            for s in &self.flat.slots {
                let src = named
                    .get(&format!("{prefix}{}", s.name))
                    .ok_or_else(|| format!("no optimizer state for '{}'", s.name))?;
                if src.size() != s.shape {
                    return Err(format!(
                        "optimizer state for '{}' has shape {:?}, the model {:?}",
                        s.name,
                        src.size(),
                        s.shape
                    ));
                }
                tch::no_grad(|| s.view(flat).copy_(src));
            }
        }
        self.t = named
            .get("adam.t")
            .ok_or("no optimizer step count")?
            .to_kind(Kind::Int64)
            .int64_value(&[]);
        Ok(())
    }
}
