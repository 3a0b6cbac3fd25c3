//! RMSprop: libtorch's C++ `torch::optim::RMSprop`, its per-parameter state read and
//! written through the shim.

use std::ffi::{c_char, c_void};

use tch::{Tensor, nn::VarStore};

use super::{OptimError, pointers, saved, shim, trainable};

unsafe extern "C" {
    fn pernav_rmsprop_new(
        params: *const *mut torch_sys::C_tensor,
        n: usize,
        lr: f64,
        alpha: f64,
        eps: f64,
        error: *mut c_char,
        error_len: usize,
    ) -> *mut c_void;
    fn pernav_rmsprop_free(optimizer: *mut c_void);
    fn pernav_rmsprop_zero_grad(
        optimizer: *mut c_void,
        error: *mut c_char,
        error_len: usize,
    ) -> i32;
    fn pernav_rmsprop_step(
        optimizer: *mut c_void,
        max_norm: f64,
        grad_norm: *mut f64,
        error: *mut c_char,
        error_len: usize,
    ) -> i32;
    fn pernav_rmsprop_get_state(
        optimizer: *mut c_void,
        index: usize,
        square_avg: *mut *mut torch_sys::C_tensor,
        step: *mut i64,
        error: *mut c_char,
        error_len: usize,
    ) -> i32;
    fn pernav_rmsprop_set_state(
        optimizer: *mut c_void,
        index: usize,
        square_avg: *const torch_sys::C_tensor,
        step: i64,
        error: *mut c_char,
        error_len: usize,
    ) -> i32;
}

/// RMSprop's hyper-parameters; the defaults are libtorch's (and tch's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RmsPropConfig {
    pub lr: f64,
    /// α, the smoothing constant of the squared-gradient average.
    pub alpha: f64,
    pub eps: f64,
}

impl RmsPropConfig {
    pub fn new(lr: f64) -> Self {
        Self {
            lr,
            alpha: 0.99,
            eps: 1e-8,
        }
    }
}

/// libtorch's C++ RMSprop over the trainable variables of one var store, in name order.
pub struct RmsProp {
    raw: std::ptr::NonNull<c_void>,
    names: Vec<String>,
    params: Vec<Tensor>,
}

// SAFETY: the C++ optimizer is only reached through `&mut self` (or `&self` for reads of
// its state), never from two threads at once; tch's own optimizer handle is Send likewise.
unsafe impl Send for RmsProp {}

impl Drop for RmsProp {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `pernav_rmsprop_new` and is freed once, here.
        unsafe { pernav_rmsprop_free(self.raw.as_ptr()) }
    }
}

impl RmsProp {
    /// # Errors
    /// libtorch refuses the options.
    pub fn new(vars: &VarStore, config: RmsPropConfig) -> Result<Self, OptimError> {
        let (names, mut params) = trainable(vars);
        let pointers = pointers(&mut params);
        let mut raw = std::ptr::null_mut();
        shim(|error, error_len| {
            // SAFETY: `pointers` are live tensors; libtorch keeps its own references to them.
            raw = unsafe {
                pernav_rmsprop_new(
                    pointers.as_ptr(),
                    pointers.len(),
                    config.lr,
                    config.alpha,
                    config.eps,
                    error,
                    error_len,
                )
            };
            i32::from(raw.is_null())
        })?;
        let raw = std::ptr::NonNull::new(raw)
            .ok_or_else(|| OptimError::Torch("no RMSprop handle".into()))?;
        Ok(Self { raw, names, params })
    }

    /// Drops the gradients (`set_to_none`).
    ///
    /// # Errors
    /// libtorch refuses (never seen).
    pub fn zero_grad(&mut self) -> Result<(), OptimError> {
        // SAFETY: a live optimizer handle.
        shim(|error, error_len| unsafe {
            pernav_rmsprop_zero_grad(self.raw.as_ptr(), error, error_len)
        })
    }

    /// One step after clipping the global gradient norm to `max_grad_norm` (0 = none).
    /// Returns the norm before clipping.
    ///
    /// # Errors
    /// A parameter without a gradient, or libtorch refusing the step.
    pub fn step(&mut self, max_grad_norm: f64) -> Result<Option<f64>, OptimError> {
        let mut grad_norm = f64::NAN;
        // SAFETY: a live optimizer handle.
        shim(|error, error_len| unsafe {
            pernav_rmsprop_step(
                self.raw.as_ptr(),
                max_grad_norm,
                &mut grad_norm,
                error,
                error_len,
            )
        })?;
        Ok((max_grad_norm > 0.0).then_some(grad_norm))
    }

    /// A snapshot of `square_avg.<var>` and `step.<var>` (an i64 scalar), on the CPU.
    ///
    /// # Errors
    /// libtorch refuses (never seen).
    pub fn state(&self) -> Result<Vec<(String, Tensor)>, OptimError> {
        let mut averages = Vec::with_capacity(self.names.len());
        let mut steps = Vec::with_capacity(self.names.len());
        for (index, name) in self.names.iter().enumerate() {
            let (mut square_avg, mut step) = (std::ptr::null_mut(), 0i64);
            // SAFETY: a live handle and an index below its parameter count; on success the
            // shim hands over a new tensor, owned from here by `Tensor::from_ptr`.
            shim(|error, error_len| unsafe {
                pernav_rmsprop_get_state(
                    self.raw.as_ptr(),
                    index,
                    &mut square_avg,
                    &mut step,
                    error,
                    error_len,
                )
            })?;
            // SAFETY: see above; non-null on success.
            let square_avg = unsafe { Tensor::from_ptr(square_avg) };
            averages.push((
                format!("square_avg.{name}"),
                square_avg.to_device(tch::Device::Cpu),
            ));
            steps.push((format!("step.{name}"), Tensor::from(step)));
        }
        averages.extend(steps);
        Ok(averages)
    }

    /// Restores what [`RmsProp::state`] returned; nothing changes unless every tensor is
    /// present with the right shape and kind.
    ///
    /// # Errors
    /// A missing, misshapen or non-finite tensor (or a negative step), by name.
    pub fn load_state(&mut self, named: &[(String, Tensor)]) -> Result<(), OptimError> {
        let mut restored = Vec::with_capacity(self.names.len());
        for (name, param) in self.names.iter().zip(&self.params) {
            let square_avg = saved(named, &format!("square_avg.{name}"), &param.detach())?;
            let key = format!("step.{name}");
            let step = saved(named, &key, &Tensor::from(0i64))?.int64_value(&[]);
            if step < 0 {
                return Err(OptimError::State {
                    name: key,
                    reason: format!("{step} is negative"),
                });
            }
            restored.push((square_avg, step));
        }
        for (index, (square_avg, step)) in restored.into_iter().enumerate() {
            // SAFETY: a live handle, an index below its parameter count, a live tensor.
            shim(|error, error_len| unsafe {
                pernav_rmsprop_set_state(
                    self.raw.as_ptr(),
                    index,
                    square_avg.as_ptr(),
                    step,
                    error,
                    error_len,
                )
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::testing::{loss, problem, weights};
    use tch::{nn, nn::OptimizerConfig};

    #[test]
    fn rmsprop_matches_tch_and_restores_exactly() {
        let (vs_a, layer_a, x, y) = problem(4);
        let (vs_b, layer_b, _, _) = problem(4);
        let mut reference = nn::RmsProp::default().build(&vs_a, 1e-3).unwrap();
        let mut ours = RmsProp::new(&vs_b, RmsPropConfig::new(1e-3)).unwrap();
        let mut checkpoint = None;
        for k in 0..30 {
            reference.zero_grad();
            loss(&layer_a, &x, &y).backward();
            reference.clip_grad_norm(1.0);
            reference.step();

            if k == 12 {
                // Save, drop, rebuild from the save: the run must not notice.
                let state = ours.state().unwrap();
                assert!(
                    state
                        .iter()
                        .any(|(k, t)| k == "step.l.weight" && t.int64_value(&[]) == 12)
                );
                ours = RmsProp::new(&vs_b, RmsPropConfig::new(1e-3)).unwrap();
                ours.load_state(&state).unwrap();
                checkpoint = Some(state);
            }
            ours.zero_grad().unwrap();
            loss(&layer_b, &x, &y).backward();
            ours.step(1.0).unwrap();
        }
        assert_eq!(
            weights(&vs_a),
            weights(&vs_b),
            "same libtorch RMSprop, same numbers"
        );

        // Control: without the restored averages the run differs.
        let (vs_c, layer_c, _, _) = problem(4);
        let mut fresh = RmsProp::new(&vs_c, RmsPropConfig::new(1e-3)).unwrap();
        for k in 0..30 {
            if k == 12 {
                fresh = RmsProp::new(&vs_c, RmsPropConfig::new(1e-3)).unwrap();
            }
            fresh.zero_grad().unwrap();
            loss(&layer_c, &x, &y).backward();
            fresh.step(1.0).unwrap();
        }
        assert_ne!(weights(&vs_a), weights(&vs_c));

        // A bad state is refused by name.
        let mut state = checkpoint.unwrap();
        state.retain(|(k, _)| k != "square_avg.l.weight");
        let err = ours.load_state(&state).unwrap_err().to_string();
        assert!(err.contains("square_avg.l.weight"), "{err}");
    }
}
