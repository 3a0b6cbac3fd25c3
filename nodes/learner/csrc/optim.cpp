// libtorch's own optimizer kernels that tch 0.27 does not bind: ATen's fused Adam (the kernel
// behind PyTorch's `Adam(fused=True)`) and the foreach norm that `clip_grad_norm_` uses.
// The state tensors stay with the caller, so a checkpoint can save and restore them.
//
// Every entry point catches libtorch's exceptions and reports them as a message: no C++
// exception crosses into Rust.

#include <ATen/ATen.h>

#include <cstring>
#include <exception>
#include <vector>

namespace {

std::vector<at::Tensor> gather(at::Tensor *const *tensors, size_t n) {
  std::vector<at::Tensor> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) out.push_back(*tensors[i]);
  return out;
}

int fail(const char *what, char *error, size_t error_len) {
  if (error_len > 0) {
    std::strncpy(error, what, error_len - 1);
    error[error_len - 1] = '\0';
  }
  return 1;
}

}  // namespace

extern "C" {

// Flush denormals to zero on the calling thread (libtorch's set_flush_denormal; OpenMP
// workers started later by this thread inherit it). Returns whether the CPU supports it.
int pernav_set_flush_denormal(int on) { return at::globalContext().setFlushDenormal(on != 0); }

// grads <- none, as PyTorch's zero_grad(set_to_none=True): the next backward writes the
// gradient instead of adding it to a zeroed one.
int pernav_clear_grads(at::Tensor *const *params, size_t n, char *error, size_t error_len) {
  try {
    for (size_t i = 0; i < n; ++i) params[i]->mutable_grad().reset();
    return 0;
  } catch (const std::exception &e) {
    return fail(e.what(), error, error_len);
  }
}

// One Adam step (Kingma & Ba) over all parameters in one fused pass:
//   g <- g · min(1, max_norm / (‖g‖₂ + 1e-6))        when max_norm > 0 (global norm)
//   t <- t + 1;  m <- β₁ m + (1 − β₁) g;  v <- β₂ v + (1 − β₂) g²
//   θ <- θ − lr · (m / (1 − β₁ᵗ)) / (√(v / (1 − β₂ᵗ)) + ε)
// `grad_norm` receives ‖g‖₂ before clipping (NaN when max_norm <= 0).
int pernav_fused_adam_step(at::Tensor *const *params, at::Tensor *const *exp_avgs,
                           at::Tensor *const *exp_avg_sqs, at::Tensor *const *steps, size_t n,
                           double lr, double beta1, double beta2, double weight_decay,
                           double eps, double max_norm, double *grad_norm, char *error,
                           size_t error_len) {
  try {
    std::vector<at::Tensor> ps = gather(params, n), grads;
    grads.reserve(n);
    for (const auto &p : ps) {
      if (!p.grad().defined()) return fail("a parameter has no gradient", error, error_len);
      grads.push_back(p.grad());
    }
    *grad_norm = std::nan("");
    if (max_norm > 0.0) {
      // As torch.nn.utils.clip_grad_norm_: one norm per tensor, the norm of those norms.
      at::Tensor total = at::linalg_vector_norm(at::stack(at::_foreach_norm(grads, 2.0)), 2.0);
      at::Tensor coef = (max_norm / (total + 1e-6)).clamp_max(1.0);
      at::_foreach_mul_(grads, coef);
      *grad_norm = total.item<double>();
    }
    std::vector<at::Tensor> ms = gather(exp_avgs, n), vs = gather(exp_avg_sqs, n),
                            ts = gather(steps, n);
    at::_foreach_add_(ts, 1.0);
    at::_fused_adam_(ps, grads, ms, vs, /*max_exp_avg_sqs=*/{}, ts, lr, beta1, beta2,
                     weight_decay, eps, /*amsgrad=*/false, /*maximize=*/false);
    return 0;
  } catch (const std::exception &e) {
    return fail(e.what(), error, error_len);
  }
}

}  // extern "C"
