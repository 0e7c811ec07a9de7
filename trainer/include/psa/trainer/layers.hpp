#pragma once
// torch::nn modules over sparse tensors: convolution, batch norm, and the conv+BN(+ReLU) and residual blocks
// MinkUNet is built from. Parameters and buffers are registered, so Module::parameters(), to(device),
// train()/eval() and serialization work as for any torch module.
#include <torch/nn/module.h>

#include <memory>

#include "psa/trainer/sparse_conv.hpp"
#include "psa/trainer/sparse_features.hpp"

namespace psa::trainer {

// Bias-free sparse convolution; weight [k^3, in, out], Kaiming-normal (fan_out, ReLU gain) like the
// MinkowskiEngine examples' weight_initialization.
class SparseConv3dImpl : public torch::nn::Module {
 public:
  SparseConv3dImpl(int in_channels, int out_channels, SparseConvParams params);
  SparseTensor forward(const SparseTensor& x);
  const SparseConvParams& params() const { return params_; }
  const at::Tensor& weight() const { return weight_; }

 private:
  SparseConvParams params_;
  at::Tensor weight_;
};

// MinkowskiBatchNorm: BatchNorm1d over the feature rows, affine (gamma = 1, beta = 0 at start).
class SparseBatchNormImpl : public torch::nn::Module {
 public:
  explicit SparseBatchNormImpl(int channels, double momentum = 0.1, double eps = 1e-5);
  SparseTensor forward(const SparseTensor& x);
  // Training statistics over every rank of `collectives` (nullptr = this process only); see
  // distributed/sync_batch_norm.hpp. Not owned.
  void set_sync(const Collectives* collectives) { sync_ = collectives; }
  const Collectives* sync() const { return sync_; }

 private:
  double momentum_, eps_;
  at::Tensor weight_, bias_, running_mean_, running_var_;
  const Collectives* sync_ = nullptr;
};

// conv -> BN -> optional ReLU, the unit of the MinkUNet stem, down and up stages.
class ConvBnImpl : public torch::nn::Module {
 public:
  ConvBnImpl(int in_channels, int out_channels, SparseConvParams params, bool relu, double bn_momentum = 0.1, double bn_eps = 1e-5);
  SparseTensor forward(const SparseTensor& x);

 private:
  std::shared_ptr<SparseConv3dImpl> conv_;
  std::shared_ptr<SparseBatchNormImpl> bn_;
  bool relu_;
};

// relu(BN(conv3(relu(BN(conv3(x))))) + shortcut(x)), shortcut = 1x1 conv + BN when the width changes.
class ResidualBlockImpl : public torch::nn::Module {
 public:
  ResidualBlockImpl(int in_channels, int out_channels, double bn_momentum = 0.1, double bn_eps = 1e-5);
  SparseTensor forward(const SparseTensor& x);

 private:
  std::shared_ptr<ConvBnImpl> conv1_, conv2_, shortcut_;
};

}  // namespace psa::trainer
