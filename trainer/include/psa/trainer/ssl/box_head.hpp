#pragma once
// PSA-SSL's box-regression head (PCDet PointHeadBox REG_FC [256, 256]): per voxel,
// Linear(in -> 256, no bias), SyncBN, ReLU, Linear(256 -> 256, no bias), SyncBN, ReLU, Linear(256 -> 8). The
// model runs it on the voxel features of both views concatenated, so its batch norm sees 2B scenes.
#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <memory>

#include "psa/trainer/collectives.hpp"
#include "psa/trainer/ssl/synced_batch_norm.hpp"

namespace torch::nn {
class LinearImpl;
}

namespace psa::trainer {

struct BoxHeadConfig {
  int in_channels = 96;      // backbone output width (MinkUNet widths.back())
  int hidden = 256;          // both hidden layers: REG_FC [256, 256]
  int code_size = 8;         // kBoxCodeSize: x, y, z, log l, w, h, cos, sin
  double bn_momentum = 0.1;  // BatchNorm1d default (PCDet builds nn.BatchNorm1d with defaults)
  double bn_eps = 1e-5;      // BatchNorm1d default

  void validate() const;  // psa::UsageError naming the field
};

class BoxHeadImpl : public torch::nn::Module {
 public:
  explicit BoxHeadImpl(BoxHeadConfig config = {});
  // features [N, in_channels] -> box codes [N, code_size]. Every rank must call it once per step (SyncBN).
  at::Tensor forward(const at::Tensor& features, const Collectives& collectives);
  const BoxHeadConfig& config() const { return config_; }

 private:
  BoxHeadConfig config_;
  std::shared_ptr<torch::nn::LinearImpl> fc1_, fc2_, out_;
  SyncedBatchNorm1d bn1_{nullptr}, bn2_{nullptr};
};
TORCH_MODULE(BoxHead);

}  // namespace psa::trainer
