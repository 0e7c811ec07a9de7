#include "psa/trainer/ssl/synced_batch_norm.hpp"

#include <ATen/core/grad_mode.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/full.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/rsqrt.h>
#include <ATen/ops/zeros.h>

#include <string>

#include "psa/common/error.hpp"
#include "psa/trainer/distributed/sync_batch_norm.hpp"
#include "psa/trainer/sparse_features.hpp"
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
  // Kept so the archive has the layout of torch::nn::BatchNorm1d; never read (momentum is never None here).
  num_batches_tracked_ = register_buffer("num_batches_tracked", at::zeros({}, at::TensorOptions().dtype(at::kLong)));
}

at::Tensor SyncedBatchNorm1dImpl::forward(const at::Tensor& x, const Collectives& collectives) {
  ssl_detail::require_matrix(x, channels_, "batch norm input");
  const auto shape = [&](const at::Tensor& t) { return t.view({1, channels_}); };
  if (!is_training()) return (x - shape(running_mean_)) * shape(at::rsqrt(running_var_ + eps_)) * shape(weight_) + shape(bias_);

  // The backbone's batch norm rules (one implementation for both): torch's kernel in one process, synchronised
  // statistics over every rank otherwise.
  const BatchNormState state{weight_, bias_, running_mean_, running_var_, /*training=*/true, momentum_, eps_, &collectives};
  return batch_norm_rows(x, state);
}

}  // namespace psa::trainer
