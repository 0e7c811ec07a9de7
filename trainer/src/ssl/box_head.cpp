#include "psa/trainer/ssl/box_head.hpp"

#include <ATen/ops/relu.h>
#include <torch/nn/modules/linear.h>

#include <string>

#include "psa/common/error.hpp"
#include "psa/trainer/row_linear.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

void BoxHeadConfig::validate() const {
  if (in_channels < 1) throw UsageError("box head in_channels must be >= 1, got " + std::to_string(in_channels));
  if (hidden < 1) throw UsageError("box head hidden must be >= 1, got " + std::to_string(hidden));
  if (code_size < 1) throw UsageError("box head code_size must be >= 1, got " + std::to_string(code_size));
}

BoxHeadImpl::BoxHeadImpl(BoxHeadConfig config) : config_(config) {
  config_.validate();
  fc1_ = register_module("fc1", torch::nn::Linear(torch::nn::LinearOptions(config_.in_channels, config_.hidden).bias(false)));
  bn1_ = register_module("bn1", SyncedBatchNorm1d(config_.hidden, config_.bn_momentum, config_.bn_eps));
  fc2_ = register_module("fc2", torch::nn::Linear(torch::nn::LinearOptions(config_.hidden, config_.hidden).bias(false)));
  bn2_ = register_module("bn2", SyncedBatchNorm1d(config_.hidden, config_.bn_momentum, config_.bn_eps));
  out_ = register_module("out", torch::nn::Linear(torch::nn::LinearOptions(config_.hidden, config_.code_size)));
}

at::Tensor BoxHeadImpl::forward(const at::Tensor& features, const Collectives& collectives) {
  ssl_detail::require_matrix(features, config_.in_channels, "box head input");
  // The Linear modules hold the parameters; row_linear runs them on the AVX-512 row kernels where it can.
  at::Tensor x = at::relu(bn1_->forward(row_linear(features, fc1_->weight, fc1_->bias), collectives));
  x = at::relu(bn2_->forward(row_linear(x, fc2_->weight, fc2_->bias), collectives));
  return row_linear(x, out_->weight, out_->bias);
}

}  // namespace psa::trainer
