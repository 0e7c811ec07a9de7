#include "psa/trainer/ssl/synced_batch_norm.hpp"

#include <ATen/core/grad_mode.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/full.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/rsqrt.h>
#include <ATen/ops/zeros.h>

#include <string>

#include "psa/common/error.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

SyncedBatchNorm1dImpl::SyncedBatchNorm1dImpl(int channels, double momentum, double eps) : channels_(channels), momentum_(momentum), eps_(eps) {
  if (channels < 1) throw UsageError("batch norm needs a positive channel count, got " + std::to_string(channels));
  if (!(momentum >= 0.0 && momentum <= 1.0)) throw UsageError("batch norm momentum must lie in [0, 1], got " + std::to_string(momentum));
  if (!(eps > 0.0)) throw UsageError("batch norm eps must be positive, got " + std::to_string(eps));
  weight_ = register_parameter("weight", at::ones({channels}));
  bias_ = register_parameter("bias", at::zeros({channels}));
  running_mean_ = register_buffer("running_mean", at::zeros({channels}));
  running_var_ = register_buffer("running_var", at::ones({channels}));
  // Kept for archive compatibility with torch::nn::BatchNorm1d; momentum is never None here, so unused.
  num_batches_tracked_ = register_buffer("num_batches_tracked", at::zeros({}, at::TensorOptions().dtype(at::kLong)));
}

at::Tensor SyncedBatchNorm1dImpl::forward(const at::Tensor& x, const Collectives& collectives) {
  ssl_detail::require_matrix(x, channels_, "batch norm input");
  const auto shape = [&](const at::Tensor& t) { return t.view({1, channels_}); };
  if (!is_training()) return (x - shape(running_mean_)) * shape(at::rsqrt(running_var_ + eps_)) * shape(weight_) + shape(bias_);

  // Sums in the input dtype (float32 for the head): E[x^2] - E[x]^2 is exact enough for post-Linear features
  // (means of order 1); the clamp keeps rounding from making the variance negative.
  const at::Tensor local_sum = x.sum(0);
  const at::Tensor local_square_sum = (x * x).sum(0);
  const at::Tensor local_count = at::full({1}, static_cast<double>(x.size(0)), x.options().requires_grad(false));
  const at::Tensor global = collectives.all_reduce_sum_differentiable(at::cat({local_sum, local_square_sum, local_count}));
  const at::Tensor global_count_tensor = global.slice(0, 2 * channels_, 2 * channels_ + 1);
  const double count = global_count_tensor.item<double>();
  if (count < 1.0) return x;

  const at::Tensor mean = global.slice(0, 0, channels_) / count;
  const at::Tensor variance = (global.slice(0, channels_, 2 * channels_) / count - mean * mean).clamp_min(0.0);
  const at::Tensor out = (x - shape(mean)) * shape(at::rsqrt(variance + eps_)) * shape(weight_) + shape(bias_);
  if (count >= 2.0) {
    at::NoGradGuard no_grad;
    running_mean_.mul_(1.0 - momentum_).add_(mean.detach(), momentum_);
    running_var_.mul_(1.0 - momentum_).add_(variance.detach() * (count / (count - 1.0)), momentum_);
    num_batches_tracked_.add_(1);
  }
  return out;
}

}  // namespace psa::trainer
