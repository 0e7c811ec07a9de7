#pragma once
// The contrastive projection head (PCDet ProjectionSparseVoxHead): dropout on the voxel features, max
// pooling per group (a cluster segment for SegContrast-style pooling, a scene for DepthContrast), then
// Linear(in -> hidden), ReLU, Linear(hidden -> out). No batch norm; the output is not normalised (info_nce does).
#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <memory>

namespace torch::nn {
class LinearImpl;
}

namespace psa::trainer {

struct ProjectionHeadConfig {
  int in_channels = 96;   // backbone output width (MinkUNet widths.back())
  int hidden = 128;       // mlp_dim [96, 128, 128]
  int out_channels = 128; // embedding size (reference: 128)
  double dropout = 0.4;   // MinkowskiDropout p before pooling

  void validate() const;  // psa::UsageError naming the field
};

class ProjectionHeadImpl : public torch::nn::Module {
 public:
  explicit ProjectionHeadImpl(ProjectionHeadConfig config = {});
  // features [N, in], group [N] integer ids in [-1, groups) (-1 rows are skipped) -> [groups, out]. A group
  // without rows pools to zeros. Dropout is active in train mode only.
  at::Tensor forward(const at::Tensor& features, const at::Tensor& group, std::int64_t groups);
  const ProjectionHeadConfig& config() const { return config_; }

 private:
  ProjectionHeadConfig config_;
  std::shared_ptr<torch::nn::LinearImpl> fc1_, fc2_;
};
TORCH_MODULE(ProjectionHead);

}  // namespace psa::trainer
