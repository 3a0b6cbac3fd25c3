//! Adam (Kingma & Ba) through ATen's fused kernel, the state held here.

use std::ffi::c_char;

use tch::{Kind, Tensor, nn::VarStore};

use super::{OptimError, pointers, saved, shim, trainable};

unsafe extern "C" {
    fn pernav_clear_grads(
        params: *const *mut torch_sys::C_tensor,
        n: usize,
        error: *mut c_char,
        error_len: usize,
    ) -> i32;
    fn pernav_fused_adam_step(
        params: *const *mut torch_sys::C_tensor,
        exp_avgs: *const *mut torch_sys::C_tensor,
        exp_avg_sqs: *const *mut torch_sys::C_tensor,
        steps: *const *mut torch_sys::C_tensor,
        n: usize,
        lr: f64,
        beta1: f64,
        beta2: f64,
        weight_decay: f64,
        eps: f64,
        max_norm: f64,
        grad_norm: *mut f64,
        error: *mut c_char,
        error_len: usize,
    ) -> i32;
}

/// Adam's hyper-parameters; the defaults are PyTorch's (and tch's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub weight_decay: f64,
}

impl AdamConfig {
    pub fn new(lr: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }
}

/// Adam over the trainable variables of one var store, in name order.
pub struct FusedAdam {
    pub config: AdamConfig,
    names: Vec<String>,
    params: Vec<Tensor>,
    /// m, the first-moment estimate per parameter.
    exp_avgs: Vec<Tensor>,
    /// v, the second-moment estimate per parameter.
    exp_avg_sqs: Vec<Tensor>,
    /// t per parameter, a float scalar as PyTorch keeps it.
    steps: Vec<Tensor>,
}

impl FusedAdam {
    /// Fresh state (m = v = 0, t = 0) for every trainable variable of `vars`.
    pub fn new(vars: &VarStore, config: AdamConfig) -> Self {
        let (names, params) = trainable(vars);
        let zeros = |p: &Tensor| p.zeros_like();
        let step = |p: &Tensor| Tensor::zeros([], (Kind::Float, p.device()));
        Self {
            config,
            exp_avgs: params.iter().map(zeros).collect(),
            exp_avg_sqs: params.iter().map(zeros).collect(),
            steps: params.iter().map(step).collect(),
            names,
            params,
        }
    }

    /// Sets the step size of the next steps (a learning-rate schedule).
    pub fn set_lr(&mut self, lr: f64) {
        self.config.lr = lr;
    }

    /// Drops the gradients (PyTorch's `set_to_none`), so the next backward writes them.
    ///
    /// # Errors
    /// libtorch refuses (never seen).
    pub fn zero_grad(&mut self) -> Result<(), OptimError> {
        let params = pointers(&mut self.params);
        // SAFETY: every pointer is a live `at::Tensor` owned by `self.params` for the call.
        shim(|error, error_len| unsafe {
            pernav_clear_grads(params.as_ptr(), params.len(), error, error_len)
        })
    }

    /// One Adam step on the gradients of the last backward, after clipping their global
    /// norm to `max_grad_norm` (0 = no clipping). Returns the norm before clipping.
    ///
    /// # Errors
    /// A parameter without a gradient, or libtorch refusing the step.
    pub fn step(&mut self, max_grad_norm: f64) -> Result<Option<f64>, OptimError> {
        let mut grad_norm = f64::NAN;
        let c = self.config;
        let params = pointers(&mut self.params);
        let exp_avgs = pointers(&mut self.exp_avgs);
        let exp_avg_sqs = pointers(&mut self.exp_avg_sqs);
        let steps = pointers(&mut self.steps);
        // SAFETY: four arrays of `params.len()` live `at::Tensor`s owned by `self`.
        shim(|error, error_len| unsafe {
            pernav_fused_adam_step(
                params.as_ptr(),
                exp_avgs.as_ptr(),
                exp_avg_sqs.as_ptr(),
                steps.as_ptr(),
                params.len(),
                c.lr,
                c.beta1,
                c.beta2,
                c.weight_decay,
                c.eps,
                max_grad_norm,
                &mut grad_norm,
                error,
                error_len,
            )
        })?;
        Ok((max_grad_norm > 0.0).then_some(grad_norm))
    }

    /// A snapshot of what a checkpoint needs: `exp_avg.<var>`, `exp_avg_sq.<var>`,
    /// `step.<var>`, on the CPU.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::with_capacity(3 * self.names.len());
        for (prefix, tensors) in [
            ("exp_avg", &self.exp_avgs),
            ("exp_avg_sq", &self.exp_avg_sqs),
            ("step", &self.steps),
        ] {
            for (name, t) in self.names.iter().zip(tensors) {
                // A copy: on the CPU `to_device` would share storage with the live state.
                out.push((
                    format!("{prefix}.{name}"),
                    t.detach().to_device(tch::Device::Cpu).copy(),
                ));
            }
        }
        out
    }

    /// Restores what [`FusedAdam::state`] returned; nothing changes unless every tensor is
    /// present with the right shape and kind.
    ///
    /// # Errors
    /// A missing, misshapen or non-finite tensor, by name.
    pub fn load_state(&mut self, named: &[(String, Tensor)]) -> Result<(), OptimError> {
        let mut sources = Vec::new();
        for (prefix, tensors) in [
            ("exp_avg", &self.exp_avgs),
            ("exp_avg_sq", &self.exp_avg_sqs),
            ("step", &self.steps),
        ] {
            for (name, like) in self.names.iter().zip(tensors) {
                sources.push(saved(named, &format!("{prefix}.{name}"), like)?);
            }
        }
        tch::no_grad(|| {
            let targets = self
                .exp_avgs
                .iter_mut()
                .chain(self.exp_avg_sqs.iter_mut())
                .chain(self.steps.iter_mut());
            for (target, source) in targets.zip(sources) {
                target.copy_(source);
            }
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::testing::{loss, problem, weights};
    use tch::{Device, nn, nn::OptimizerConfig};

    #[test]
    fn matches_libtorch_adam_with_clipping() {
        // The same problem stepped by tch's (C++ torch::optim) Adam and by the fused kernel.
        let (vs_a, layer_a, x, y) = problem(3);
        let (vs_b, layer_b, _, _) = problem(3);
        let mut reference = nn::Adam::default().build(&vs_a, 1e-2).unwrap();
        let mut fused = FusedAdam::new(&vs_b, AdamConfig::new(1e-2));
        for _ in 0..25 {
            reference.zero_grad();
            loss(&layer_a, &x, &y).backward();
            reference.clip_grad_norm(1.0);
            reference.step();

            fused.zero_grad().unwrap();
            loss(&layer_b, &x, &y).backward();
            let norm = fused.step(1.0).unwrap().unwrap();
            assert!(norm > 0.0);
        }
        let (a, b) = (weights(&vs_a), weights(&vs_b));
        let worst = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-5,
            "fused Adam drifted from libtorch's Adam by {worst}"
        );
        let (start, end) = (
            loss(&problem(3).1, &x, &y).double_value(&[]),
            loss(&layer_b, &x, &y).double_value(&[]),
        );
        assert!(
            end < 0.8 * start,
            "25 steps should cut the loss: {start} -> {end}"
        );
    }

    #[test]
    fn restored_state_continues_identically() {
        let run = |split: Option<usize>| -> Vec<f32> {
            let (vs, layer, x, y) = problem(5);
            let mut adam = FusedAdam::new(&vs, AdamConfig::new(1e-2));
            for k in 0..20 {
                if split == Some(k) {
                    // Save, throw the optimizer away, and build a fresh one from the save.
                    let state = adam.state();
                    adam = FusedAdam::new(&vs, AdamConfig::new(1e-2));
                    adam.load_state(&state).unwrap();
                }
                adam.zero_grad().unwrap();
                loss(&layer, &x, &y).backward();
                adam.step(0.0).unwrap();
            }
            weights(&vs)
        };
        let whole = run(None);
        assert_eq!(
            whole,
            run(Some(9)),
            "a restored Adam must continue bit for bit"
        );
        // Without the moments the run differs (so the test above can fail).
        let (vs, layer, x, y) = problem(5);
        let mut adam = FusedAdam::new(&vs, AdamConfig::new(1e-2));
        for k in 0..20 {
            if k == 9 {
                adam = FusedAdam::new(&vs, AdamConfig::new(1e-2));
            }
            adam.zero_grad().unwrap();
            loss(&layer, &x, &y).backward();
            adam.step(0.0).unwrap();
        }
        assert_ne!(whole, weights(&vs));
    }

    #[test]
    fn bad_state_is_refused_by_name_and_changes_nothing() {
        let (vs, _, _, _) = problem(1);
        let mut adam = FusedAdam::new(&vs, AdamConfig::new(1e-2));
        let mut state = adam.state();
        state.retain(|(k, _)| k != "exp_avg_sq.l.bias");
        let err = adam.load_state(&state).unwrap_err().to_string();
        assert!(
            err.contains("exp_avg_sq.l.bias") && err.contains("missing"),
            "{err}"
        );

        let mut state = adam.state();
        state[0].1 = Tensor::ones([2, 2], (Kind::Float, Device::Cpu));
        let err = adam.load_state(&state).unwrap_err().to_string();
        assert!(err.contains(&state[0].0), "{err}");

        let mut state = adam.state();
        let _ = state[1].1.fill_(f64::NAN);
        assert!(
            adam.load_state(&state)
                .unwrap_err()
                .to_string()
                .contains("not finite")
        );
        assert!(
            adam.state()
                .iter()
                .all(|(_, t)| t.abs().sum(Kind::Float).double_value(&[]) == 0.0)
        );
    }

    #[test]
    fn a_step_without_gradients_is_an_error() {
        let (vs, _, _, _) = problem(1);
        let mut adam = FusedAdam::new(&vs, AdamConfig::new(1e-2));
        let err = adam.step(1.0).unwrap_err().to_string();
        assert!(err.contains("no gradient"), "{err}");
    }
}
