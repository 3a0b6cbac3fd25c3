// libtorch's optimizers where tch 0.27 falls short: ATen's fused Adam (the kernel behind
// PyTorch's `Adam(fused=True)`), whose state tensors stay with the caller, and libtorch's
// C++ RMSprop with its per-parameter state readable and writable. Both so that a
// checkpoint can save and restore the optimizer, which tch's wrappers cannot.
//
// Every entry point catches libtorch's exceptions and reports them as a message: no C++
// exception crosses into Rust.

#include <ATen/ATen.h>
#include <torch/optim/rmsprop.h>

#include <cmath>
#include <cstring>
#include <exception>
#include <stdexcept>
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

// As torch.nn.utils.clip_grad_norm_: one norm per tensor, the norm of those norms, every
// gradient scaled by min(1, max_norm / (norm + 1e-6)). Returns the norm before clipping.
double clip_grad_norm(std::vector<at::Tensor> &grads, double max_norm) {
  at::Tensor total = at::linalg_vector_norm(at::stack(at::_foreach_norm(grads, 2.0)), 2.0);
  at::Tensor coef = (max_norm / (total + 1e-6)).clamp_max(1.0);
  at::_foreach_mul_(grads, coef);
  return total.item<double>();
}

std::vector<at::Tensor> gradients(const std::vector<at::Tensor> &params) {
  std::vector<at::Tensor> grads;
  grads.reserve(params.size());
  for (const auto &p : params) {
    if (!p.grad().defined()) throw std::runtime_error("a parameter has no gradient");
    grads.push_back(p.grad());
  }
  return grads;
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
    std::vector<at::Tensor> ps = gather(params, n), grads = gradients(ps);
    *grad_norm = max_norm > 0.0 ? clip_grad_norm(grads, max_norm) : std::nan("");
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

// libtorch's C++ RMSprop (Hinton's; tch's RmsProp is the same class) over `params`:
//   v <- α v + (1 − α) g²;  θ <- θ − lr · g / (√v + ε)
// Returns an owned handle, or null with `error` set.
void *pernav_rmsprop_new(at::Tensor *const *params, size_t n, double lr, double alpha,
                         double eps, char *error, size_t error_len) {
  try {
    auto options = torch::optim::RMSpropOptions(lr).alpha(alpha).eps(eps);
    return new torch::optim::RMSprop(gather(params, n), options);
  } catch (const std::exception &e) {
    fail(e.what(), error, error_len);
    return nullptr;
  }
}

void pernav_rmsprop_free(void *optimizer) {
  delete static_cast<torch::optim::RMSprop *>(optimizer);
}

int pernav_rmsprop_zero_grad(void *optimizer, char *error, size_t error_len) {
  try {
    static_cast<torch::optim::RMSprop *>(optimizer)->zero_grad(/*set_to_none=*/true);
    return 0;
  } catch (const std::exception &e) {
    return fail(e.what(), error, error_len);
  }
}

int pernav_rmsprop_step(void *optimizer, double max_norm, double *grad_norm, char *error,
                        size_t error_len) {
  try {
    auto *opt = static_cast<torch::optim::RMSprop *>(optimizer);
    std::vector<at::Tensor> grads = gradients(opt->param_groups().at(0).params());
    *grad_norm = max_norm > 0.0 ? clip_grad_norm(grads, max_norm) : std::nan("");
    opt->step();
    return 0;
  } catch (const std::exception &e) {
    return fail(e.what(), error, error_len);
  }
}

// Parameter `index`'s state: a new tensor (zeros before the first step, when libtorch has
// none yet: it would start from exactly that) and the step count.
int pernav_rmsprop_get_state(void *optimizer, size_t index, at::Tensor **square_avg,
                             int64_t *step, char *error, size_t error_len) {
  try {
    auto *opt = static_cast<torch::optim::RMSprop *>(optimizer);
    const at::Tensor &p = opt->param_groups().at(0).params().at(index);
    auto found = opt->state().find(p.unsafeGetTensorImpl());
    if (found == opt->state().end()) {
      *square_avg = new at::Tensor(at::zeros_like(p, at::MemoryFormat::Preserve));
      *step = 0;
    } else {
      auto &state = static_cast<torch::optim::RMSpropParamState &>(*found->second);
      *square_avg = new at::Tensor(state.square_avg().detach().clone());
      *step = state.step();
    }
    return 0;
  } catch (const std::exception &e) {
    return fail(e.what(), error, error_len);
  }
}

int pernav_rmsprop_set_state(void *optimizer, size_t index, const at::Tensor *square_avg,
                             int64_t step, char *error, size_t error_len) {
  try {
    auto *opt = static_cast<torch::optim::RMSprop *>(optimizer);
    const at::Tensor &p = opt->param_groups().at(0).params().at(index);
    if (!square_avg->sizes().equals(p.sizes()))
      return fail("square_avg has another shape than its parameter", error, error_len);
    auto state = std::make_unique<torch::optim::RMSpropParamState>();
    state->step(step);
    state->square_avg(square_avg->detach().clone().to(p.options()));
    opt->state()[p.unsafeGetTensorImpl()] = std::move(state);
    return 0;
  } catch (const std::exception &e) {
    return fail(e.what(), error, error_len);
  }
}

}  // extern "C"
