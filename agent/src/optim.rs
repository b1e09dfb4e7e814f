//! Adam (Kingma & Ba, PyTorch's defaults: β 0.9/0.999, ε 1e-8, no weight
//! decay), kept here rather than tch's because a resumable checkpoint must
//! hold the moment estimates, which tch's optimizer does not expose.

use std::collections::BTreeMap;

use tch::{Kind, Tensor};

/// Adam's state for a set of named variables.
#[derive(Debug)]
pub struct Adam {
    /// Learning rate.
    pub lr: f64,
    /// Steps taken (for the bias correction).
    pub t: i64,
    vars: BTreeMap<String, Tensor>,
    m: BTreeMap<String, Tensor>,
    v: BTreeMap<String, Tensor>,
}

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

impl Adam {
    /// Adam over the trainable variables of `vs`, fresh moments.
    pub fn new(vs: &tch::nn::VarStore, lr: f64) -> Self {
        let vars: BTreeMap<String, Tensor> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .collect();
        let zeros = |t: &Tensor| t.zeros_like().set_requires_grad(false);
        let m = vars.iter().map(|(k, t)| (k.clone(), zeros(t))).collect();
        let v = vars.iter().map(|(k, t)| (k.clone(), zeros(t))).collect();
        Self {
            lr,
            t: 0,
            vars,
            m,
            v,
        }
    }

    /// Clears the gradients.
    pub fn zero_grad(&mut self) {
        for t in self.vars.values_mut() {
            let mut g = t.grad();
            if g.defined() {
                let _ = g.detach_().zero_();
            }
        }
    }

    /// One update from the current gradients.
    pub fn step(&mut self) {
        self.t += 1;
        let c1 = 1.0 - BETA1.powi(self.t as i32);
        let c2 = 1.0 - BETA2.powi(self.t as i32);
        let step = self.lr / c1;
        tch::no_grad(|| {
            for (k, p) in self.vars.iter_mut() {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let m = self.m.get_mut(k).expect("same keys");
                let v = self.v.get_mut(k).expect("same keys");
                let _ = m.g_mul_scalar_(BETA1).g_add_(&(&g * (1.0 - BETA1)));
                let _ = v
                    .g_mul_scalar_(BETA2)
                    .addcmul_(&g, &g.g_mul_scalar(1.0 - BETA2));
                let denom = (v.g_div_scalar(c2)).sqrt() + EPS;
                let _ = p.addcdiv_(m, &denom.g_mul_scalar(-1.0 / step));
            }
        });
    }

    /// The moments as named tensors, for a checkpoint.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (k, t) in &self.m {
            out.push((format!("adam.m.{k}"), t.shallow_clone()));
        }
        for (k, t) in &self.v {
            out.push((format!("adam.v.{k}"), t.shallow_clone()));
        }
        out.push(("adam.t".into(), Tensor::from(self.t)));
        out
    }

    /// Restores the moments from a checkpoint's named tensors.
    pub fn load_state(&mut self, named: &BTreeMap<String, Tensor>) -> Result<(), String> {
        for (prefix, map) in [("adam.m.", &mut self.m), ("adam.v.", &mut self.v)] {
            for (k, t) in map.iter_mut() {
                let src = named
                    .get(&format!("{prefix}{k}"))
                    .ok_or_else(|| format!("no optimizer state for '{k}'"))?;
                if src.size() != t.size() {
                    return Err(format!(
                        "optimizer state for '{k}' has shape {:?}, the model {:?}",
                        src.size(),
                        t.size()
                    ));
                }
                tch::no_grad(|| t.copy_(src));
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
