#pragma once
// The detector: the MinkUNet backbone (randomly initialised or loaded from psa-train's backbone.pt), its per-voxel
// features pooled into a bird's-eye-view map (each cell takes the element-wise maximum of the voxels above it, plus
// with bev_geometry the cell's highest and lowest voxel z and its occupancy), a small 2-D convolution trunk, and the CenterPoint-style heads of center_head.hpp (a heat map per class and the
// 8 regression channels). The head is separate from the backbone so that another head (Part-A2-free) can follow.
#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "psa/trainer/det/center_head.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer::det {

// Dense BEV map [frames, C, rows, cols] of per-voxel features [N, C]: voxel i goes to the cell under its metric
// (x, y) = xy[i] in frame frame_of[i]; a cell holds the element-wise maximum of its voxels, 0 where it has none.
// Voxels outside the grid are left out. Differentiable in `features` (the gradient goes to each cell's maximum).
at::Tensor scatter_to_bev(const at::Tensor& features, const at::Tensor& xy, const at::Tensor& frame_of, std::int64_t frames, const BevGrid& grid);

struct DetectionModelConfig {
  MinkUNetConfig backbone = MinkUNetConfig::cpu();  // the trunk psa-train pretrains
  std::vector<std::string> classes = {"Car", "Pedestrian", "Cyclist"};  // KITTI type names, one heat map each
  int bev_channels = 32;                            // width of the 2-D trunk: 32 keeps prediction within 1.5x the backbone forward (bench_detect)
  int bev_layers = 2;                               // 3 x 3 conv + BN + ReLU layers of the 2-D trunk
  int head_channels = 0;                            // > 0: a 3 x 3 conv + BN + ReLU of this width of its own before each head
                                                    // (CenterPoint's separate heads); 0: both 1 x 1 heads read the trunk
  bool bev_geometry = true;                         // also feed each cell's highest and lowest input z and its occupancy to the trunk:
                                                    // the max-pooled features alone leave the box z 0.26 m off (median) on sloped ground
  double heatmap_prior = 0.1;                       // initial centre probability: bias -log((1 - p) / p) (CenterNet)
  BevGrid grid;                                     // the BEV map's range and cell

  int num_classes() const { return static_cast<int>(classes.size()); }
  void validate() const;  // psa::UsageError naming the field
  bool operator==(const DetectionModelConfig&) const = default;
};

struct DetectionOutput {
  at::Tensor logits;      // [frames, classes, rows, cols]
  at::Tensor regression;  // [frames, kCenterRegression, rows, cols]
};

// The heat maps and the trunk's BEV features the regression head reads; prediction evaluates the regression only
// at the decoded peaks (regression_at) instead of over the whole map.
struct DetectionFeatures {
  at::Tensor logits;  // [frames, classes, rows, cols]
  at::Tensor trunk;   // [frames, channels, rows, cols]
};

class DetectionModelImpl : public torch::nn::Module {
 public:
  explicit DetectionModelImpl(DetectionModelConfig config = {});
  // `batch` from make_voxel_batch: its features' first two columns are each voxel's metric x, y.
  DetectionOutput forward(const VoxelBatch& batch);
  DetectionFeatures forward_features(const VoxelBatch& batch);
  // The regression head at flat cells (row * cols + col, [K] int64) of one frame's trunk features [C, rows, cols]:
  // [K, kCenterRegression], equal to forward()'s regression at those cells up to float rounding. Eval mode only
  // (batch norm from its running statistics); psa::Error otherwise.
  at::Tensor regression_at(const at::Tensor& trunk, const at::Tensor& cells) const;
  MinkUNet& backbone() { return backbone_; }
  // The parameters of the BEV trunk and heads (everything but the backbone): the warm-up phase trains these only.
  std::vector<at::Tensor> head_parameters() const;
  const DetectionModelConfig& config() const { return config_; }

 private:
  DetectionModelConfig config_;
  MinkUNet backbone_{nullptr};
  torch::nn::Sequential trunk_{nullptr};
  torch::nn::Sequential heatmap_hidden_{nullptr}, regression_hidden_{nullptr};  // empty with head_channels 0
  torch::nn::Conv2d heatmap_{nullptr}, regression_{nullptr};
};
TORCH_MODULE(DetectionModel);

// The model file psa-detect writes and reads (model.pt), a versioned libtorch archive:
//   format "psa-ssl/detection-model", version 1; config/... backbone, classes (comma-separated), bev_channels,
//   bev_layers, bev_geometry (0/1; absent in files written before it existed, which read as 0), head_channels (absent
//   reads as 0), heatmap_prior, grid x_min x_max y_min y_max cell; model: the module's parameters and buffers.
void save_detection_model(const DetectionModelImpl& model, const std::filesystem::path& file);
DetectionModelConfig read_detection_model_config(const std::filesystem::path& file);
DetectionModel load_detection_model(const std::filesystem::path& file);
// Copies a psa-train backbone.pt (checkpoint.hpp) into the model's backbone, tensor by tensor; the backbone
// configurations must agree. Throws psa::Error naming the file otherwise.
void load_pretrained_backbone(DetectionModelImpl& model, const std::filesystem::path& checkpoint);

}  // namespace psa::trainer::det
