//! Optimizers whose state a checkpoint can save: Adam through libtorch's fused kernel,
//! `at::_fused_adam_` (what PyTorch runs for `torch.optim.Adam(fused=True)`), with the
//! moment estimates held here; and libtorch's C++ RMSprop with its running averages read
//! and written through `csrc/optim.cpp`.
//!
//! Why not tch's `nn::Adam` / `nn::RmsProp`: they wrap libtorch's C++ optimizers and keep
//! their state where nothing can read it, so a resumed run restarted the moments and
//! drifted; and C++ Adam steps each parameter with a dozen separate kernels. The kernels,
//! the optimizers and the clipping norm are libtorch's; the shim only forwards to them.

mod adam;
mod rmsprop;

use std::ffi::{CStr, c_char};

use tch::{Tensor, nn::VarStore};

pub use adam::{AdamConfig, FusedAdam};
pub use rmsprop::{RmsProp, RmsPropConfig};

unsafe extern "C" {
    fn pernav_set_flush_denormal(on: i32) -> i32;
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

pub(crate) fn pointers(tensors: &mut [Tensor]) -> Vec<*mut torch_sys::C_tensor> {
    tensors.iter_mut().map(Tensor::as_mut_ptr).collect()
}

/// Runs one shim call, handing it an error buffer; a non-zero status becomes the message
/// the shim wrote.
pub(crate) fn shim(call: impl FnOnce(*mut c_char, usize) -> i32) -> Result<(), OptimError> {
    let mut error = [0 as c_char; 512];
    if call(error.as_mut_ptr(), error.len()) == 0 {
        return Ok(());
    }
    // SAFETY: the shim always NUL-terminates what it writes into `error`.
    let message = unsafe { CStr::from_ptr(error.as_ptr()) };
    Err(OptimError::Torch(message.to_string_lossy().into_owned()))
}

/// The trainable variables of `vars` in name order (the order state is saved in).
pub(crate) fn trainable(vars: &VarStore) -> (Vec<String>, Vec<Tensor>) {
    let mut named: Vec<(String, Tensor)> = vars
        .variables()
        .into_iter()
        .filter(|(_, t)| t.requires_grad())
        .collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    named.into_iter().unzip()
}

/// `key` from a saved state, checked against the tensor it will replace.
pub(crate) fn saved<'a>(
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

/// A tiny regression problem for the optimizer tests.
#[cfg(test)]
pub(crate) mod testing {
    use tch::{Device, Kind, Tensor, nn, nn::VarStore};

    pub fn problem(seed: i64) -> (VarStore, nn::Linear, Tensor, Tensor) {
        let _generator = crate::rl::seeded(seed);
        let vs = VarStore::new(Device::Cpu);
        let layer = nn::linear(vs.root() / "l", 8, 3, Default::default());
        let x = Tensor::randn([16, 8], (Kind::Float, Device::Cpu));
        let y = Tensor::randn([16, 3], (Kind::Float, Device::Cpu));
        (vs, layer, x, y)
    }

    pub fn loss(layer: &nn::Linear, x: &Tensor, y: &Tensor) -> Tensor {
        use tch::nn::Module;
        layer.forward(x).mse_loss(y, tch::Reduction::Mean) * 100.0
    }

    pub fn weights(vs: &VarStore) -> Vec<f32> {
        let mut named: Vec<_> = vs.variables().into_iter().collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        named
            .iter()
            .flat_map(|(_, t)| Vec::<f32>::try_from(&t.flatten(0, -1)).unwrap())
            .collect()
    }
}
