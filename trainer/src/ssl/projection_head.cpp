#include "psa/trainer/ssl/projection_head.hpp"

#include <ATen/ops/relu.h>
#include <torch/nn/modules/linear.h>

#include <string>

#include "psa/common/error.hpp"
#include "psa/trainer/hashed_dropout.hpp"
#include "psa/trainer/pooling.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

void ProjectionHeadConfig::validate() const {
  if (in_channels < 1) throw UsageError("projection head in_channels must be >= 1, got " + std::to_string(in_channels));
  if (hidden < 1) throw UsageError("projection head hidden must be >= 1, got " + std::to_string(hidden));
  if (out_channels < 1) throw UsageError("projection head out_channels must be >= 1, got " + std::to_string(out_channels));
  if (!(dropout >= 0.0 && dropout < 1.0)) throw UsageError("projection head dropout must lie in [0, 1), got " + std::to_string(dropout));
}

ProjectionHeadImpl::ProjectionHeadImpl(ProjectionHeadConfig config) : config_(config) {
  config_.validate();
  fc1_ = register_module("fc1", torch::nn::Linear(config_.in_channels, config_.hidden));
  fc2_ = register_module("fc2", torch::nn::Linear(config_.hidden, config_.out_channels));
}

at::Tensor ProjectionHeadImpl::forward(const at::Tensor& features, const at::Tensor& group, std::int64_t groups) {
  ssl_detail::require_matrix(features, config_.in_channels, "projection head input");
  const at::Tensor dropped = hashed_dropout(features, config_.dropout, is_training());
  const at::Tensor pooled = segment_max_pool(dropped, group, groups);
  return fc2_->forward(at::relu(fc1_->forward(pooled)));
}

}  // namespace psa::trainer
