#include "psa/trainer/distributed/sync_batch_norm.hpp"

#include <ATen/ATen.h>

#include <string>

#include "psa/common/error.hpp"
#include "psa/trainer/layers.hpp"

namespace psa::trainer {

at::Tensor sync_batch_norm(const at::Tensor& features, const BatchNormState& state, const Collectives& collectives) {
  if (features.dim() != 2) throw Error("sync_batch_norm needs [rows, channels] features, got " + std::to_string(features.dim()) + " dimensions");
  const std::int64_t channels = features.size(1);
  // Pass 1: sum and count over every rank give the mean.
  const at::Tensor count = at::full({1}, static_cast<double>(features.size(0)), features.options().requires_grad(false));
  const at::Tensor totals = collectives.all_reduce_sum_differentiable(at::cat({features.sum(0), count}, 0));
  const double total_rows = totals[channels].item<double>();
  if (total_rows == 0) return features;  // every rank is empty, so every rank returns here
  const at::Tensor mean = totals.narrow(0, 0, channels) / total_rows;
  // Pass 2: the centred sum of squares, as accurate as a local two-pass variance.
  const at::Tensor centred = features - mean;
  const at::Tensor var = collectives.all_reduce_sum_differentiable((centred * centred).sum(0)) / total_rows;
  at::Tensor out = centred * at::rsqrt(var + state.eps);
  if (state.weight.defined()) out = out * state.weight;
  if (state.bias.defined()) out = out + state.bias;
  // torch keeps the unbiased variance, which a single row does not have; as in the local one-row case
  // (sparse_features.cpp), such a batch leaves both running statistics alone.
  if (state.training && total_rows > 1) {
    at::NoGradGuard no_grad;
    if (state.running_mean.defined()) state.running_mean.mul_(1 - state.momentum).add_(mean.detach(), state.momentum);
    if (state.running_var.defined())
      state.running_var.mul_(1 - state.momentum).add_(var.detach() * (total_rows / (total_rows - 1)), state.momentum);
  }
  return out;
}

std::size_t enable_sync_batch_norm(torch::nn::Module& module, const Collectives* collectives) {
  std::size_t n = 0;
  for (const auto& m : module.modules(/*include_self=*/true))
    if (auto* bn = m->as<SparseBatchNormImpl>()) {
      bn->set_sync(collectives);
      ++n;
    }
  return n;
}

}  // namespace psa::trainer
