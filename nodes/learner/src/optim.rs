//! Optimizers whose state a checkpoint can save: Adam through libtorch's fused kernel,
//! `at::_fused_adam_` (what PyTorch runs for `torch.optim.Adam(fused=True)`), with the
//! moment estimates held here; and libtorch's C++ RMSprop with its running averages read
//! and written through `csrc/optim.cpp`.
//!
//! Why not tch's `nn::Adam` / `nn::RmsProp`: they wrap libtorch's C++ optimizers and keep
//! their state where nothing can read it, so a resumed run restarted the moments and
//! drifted; and C++ Adam steps each parameter with a dozen separate kernels. The kernels,
//! the optimizers and the clipping norm are libtorch's; the shim only forwards to them.

use std::ffi::{CStr, c_char, c_void};

use tch::{Kind, Tensor, nn::VarStore};

unsafe extern "C" {
    fn pernav_set_flush_denormal(on: i32) -> i32;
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

/// Flushes denormal floats to zero on this thread and the libtorch worker threads it
/// starts afterwards (PyTorch's `torch.set_flush_denormal(True)`); returns whether the CPU
/// can.
///
/// Why: a ReLU unit that stops firing gets exact-zero gradients, so Adam's first moment of
/// its weights decays by β₁ per step into the denormal range, where x86 arithmetic is tens
/// of times slower; measured here, that took Adam's step from 0.17 ms to 0.7 ms. Values
/// below 1.2e-38 do not matter to learning.
pub fn flush_denormals() -> bool {
    // SAFETY: sets a flag of the calling thread's floating-point unit; no memory involved.
    unsafe { pernav_set_flush_denormal(1) != 0 }
}

#[derive(Debug, thiserror::Error)]
pub enum OptimError {
    #[error("libtorch: {0}")]
    Torch(String),
    #[error("optimizer state `{name}`: {reason}")]
    State { name: String, reason: String },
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

fn pointers(tensors: &mut [Tensor]) -> Vec<*mut torch_sys::C_tensor> {
    tensors.iter_mut().map(Tensor::as_mut_ptr).collect()
}

/// Runs one shim call, handing it an error buffer; a non-zero status becomes the message
/// the shim wrote.
fn shim(call: impl FnOnce(*mut c_char, usize) -> i32) -> Result<(), OptimError> {
    let mut error = [0 as c_char; 512];
    if call(error.as_mut_ptr(), error.len()) == 0 {
        return Ok(());
    }
    // SAFETY: the shim always NUL-terminates what it writes into `error`.
    let message = unsafe { CStr::from_ptr(error.as_ptr()) };
    Err(OptimError::Torch(message.to_string_lossy().into_owned()))
}

/// The trainable variables of `vars` in name order (the order state is saved in).
fn trainable(vars: &VarStore) -> (Vec<String>, Vec<Tensor>) {
    let mut named: Vec<(String, Tensor)> = vars
        .variables()
        .into_iter()
        .filter(|(_, t)| t.requires_grad())
        .collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    named.into_iter().unzip()
}

/// `key` from a saved state, checked against the tensor it will replace.
fn saved<'a>(
    named: &'a [(String, Tensor)],
    key: &str,
    like: &Tensor,
) -> Result<&'a Tensor, OptimError> {
    let bad = |reason: String| OptimError::State {
        name: key.into(),
        reason,
    };
    let (_, t) = named
        .iter()
        .find(|(k, _)| k == key)
        .ok_or_else(|| bad("missing".into()))?;
    if t.size() != like.size() || t.kind() != like.kind() {
        return Err(bad(format!(
            "{:?} {:?}, expected {:?} {:?}",
            t.kind(),
            t.size(),
            like.kind(),
            like.size()
        )));
    }
    if !bool::try_from(t.isfinite().all()).unwrap_or(false) {
        return Err(bad("not finite".into()));
    }
    Ok(t)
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
    use tch::{Device, nn, nn::OptimizerConfig};

    fn problem(seed: i64) -> (VarStore, nn::Linear, Tensor, Tensor) {
        // libtorch's generator is global: hold it from seeding to the last draw.
        static SEEDING: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = SEEDING.lock().unwrap_or_else(|p| p.into_inner());
        tch::manual_seed(seed);
        let vs = VarStore::new(Device::Cpu);
        let layer = nn::linear(vs.root() / "l", 8, 3, Default::default());
        let x = Tensor::randn([16, 8], (Kind::Float, Device::Cpu));
        let y = Tensor::randn([16, 3], (Kind::Float, Device::Cpu));
        (vs, layer, x, y)
    }

    fn loss(layer: &nn::Linear, x: &Tensor, y: &Tensor) -> Tensor {
        use tch::nn::Module;
        layer.forward(x).mse_loss(y, tch::Reduction::Mean) * 100.0
    }

    fn weights(vs: &VarStore) -> Vec<f32> {
        let mut named: Vec<_> = vs.variables().into_iter().collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        named
            .iter()
            .flat_map(|(_, t)| Vec::<f32>::try_from(&t.flatten(0, -1)).unwrap())
            .collect()
    }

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

    #[test]
    fn a_step_without_gradients_is_an_error() {
        let (vs, _, _, _) = problem(1);
        let mut adam = FusedAdam::new(&vs, AdamConfig::new(1e-2));
        let err = adam.step(1.0).unwrap_err().to_string();
        assert!(err.contains("no gradient"), "{err}");
    }
}
