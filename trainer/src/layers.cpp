#include "psa/trainer/layers.hpp"

#include <ATen/ops/randn.h>
#include <ATen/ops/ones.h>
#include <ATen/ops/zeros.h>

#include <cmath>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

SparseConv3dImpl::SparseConv3dImpl(int in_channels, int out_channels, SparseConvParams params) : params_(params) {
  if (in_channels < 1 || out_channels < 1)
    throw UsageError("sparse convolution needs positive channel counts, got " + std::to_string(in_channels) + " -> " + std::to_string(out_channels));
  if (params.kernel_size < 1) throw UsageError("sparse convolution kernel size must be >= 1, got " + std::to_string(params.kernel_size));
  const std::int64_t volume = static_cast<std::int64_t>(params.kernel_size) * params.kernel_size * params.kernel_size;
  const double std_dev = std::sqrt(2.0 / static_cast<double>(volume * out_channels));
  weight_ = register_parameter("weight", at::randn({volume, in_channels, out_channels}).mul_(std_dev));
}

SparseTensor SparseConv3dImpl::forward(const SparseTensor& x) { return sparse_conv(x, weight_, params_); }

SparseBatchNormImpl::SparseBatchNormImpl(int channels, double momentum, double eps) : momentum_(momentum), eps_(eps) {
  if (channels < 1) throw UsageError("batch norm needs a positive channel count, got " + std::to_string(channels));
  weight_ = register_parameter("weight", at::ones({channels}));
  bias_ = register_parameter("bias", at::zeros({channels}));
  running_mean_ = register_buffer("running_mean", at::zeros({channels}));
  running_var_ = register_buffer("running_var", at::ones({channels}));
}

SparseTensor SparseBatchNormImpl::forward(const SparseTensor& x) {
  return batch_norm(x, BatchNormState{weight_, bias_, running_mean_, running_var_, is_training(), momentum_, eps_, sync_});
}

ConvBnImpl::ConvBnImpl(int in_channels, int out_channels, SparseConvParams params, bool relu, double bn_momentum, double bn_eps) : relu_(relu) {
  conv_ = register_module("conv", std::make_shared<SparseConv3dImpl>(in_channels, out_channels, params));
  bn_ = register_module("bn", std::make_shared<SparseBatchNormImpl>(out_channels, bn_momentum, bn_eps));
}

SparseTensor ConvBnImpl::forward(const SparseTensor& x) {
  SparseTensor y = bn_->forward(conv_->forward(x));
  return relu_ ? relu(y) : y;
}

ResidualBlockImpl::ResidualBlockImpl(int in_channels, int out_channels, double bn_momentum, double bn_eps) {
  const SparseConvParams k3{3, 1, 1, false};
  conv1_ = register_module("conv1", std::make_shared<ConvBnImpl>(in_channels, out_channels, k3, true, bn_momentum, bn_eps));
  conv2_ = register_module("conv2", std::make_shared<ConvBnImpl>(out_channels, out_channels, k3, false, bn_momentum, bn_eps));
  if (in_channels != out_channels)
    shortcut_ = register_module("shortcut",
                                std::make_shared<ConvBnImpl>(in_channels, out_channels, SparseConvParams{1, 1, 1, false}, false, bn_momentum, bn_eps));
}

SparseTensor ResidualBlockImpl::forward(const SparseTensor& x) {
  const SparseTensor main = conv2_->forward(conv1_->forward(x));
  return relu(add_features(main, shortcut_ ? shortcut_->forward(x) : x));
}

}  // namespace psa::trainer
