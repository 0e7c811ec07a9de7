#pragma once
// A sparse tensor: one feature row per active voxel, the voxels being the coordinate set at `stride` in a
// shared CoordinateManager. Operators return new tensors that share the manager, so every level's
// coordinates and kernel maps are built once per batch.
#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "psa/trainer/coordinate_manager.hpp"
#include "psa/trainer/voxelize.hpp"

namespace psa::trainer {

class SparseTensor {
 public:
  SparseTensor() = default;
  // Raw constructor: [N, 4] integer (batch, x, y, z) coordinates and [N, C] features on the same device. Throws
  // psa::Error for mismatched rows, a duplicate coordinate (naming it), a negative batch index or a bad shape.
  SparseTensor(const at::Tensor& coordinates, const at::Tensor& features, EngineOptions options = {});
  // Features on the coordinate set `stride` of an existing manager (what operators build).
  SparseTensor(std::shared_ptr<CoordinateManager> manager, int stride, at::Tensor features);

  // Same voxels, new features (after batch norm, ReLU, ...); the row count must match.
  SparseTensor with_features(at::Tensor features) const;

  const at::Tensor& features() const { return features_; }
  // [rows, 4] int32 (batch, x, y, z) on the level grid: a voxel at stride s covers s^3 stride-1 voxels.
  at::Tensor coordinates() const;
  int stride() const { return stride_; }
  std::int64_t rows() const { return features_.size(0); }
  std::int64_t channels() const { return features_.size(1); }
  std::int64_t batch_size() const { return manager_->batch_size(); }
  const std::shared_ptr<CoordinateManager>& manager() const { return manager_; }
  bool defined() const { return manager_ != nullptr; }
  // True when both tensors have the same voxels in the same row order.
  bool same_sites(const SparseTensor& other) const { return manager_ == other.manager_ && stride_ == other.stride_; }

 private:
  std::shared_ptr<CoordinateManager> manager_;
  int stride_ = 1;
  at::Tensor features_;
};

// A batch of voxelised frames as one sparse tensor: frame b gets batch index b and rows
// [row_offsets[b], row_offsets[b + 1]).
struct VoxelBatch {
  SparseTensor tensor;                   // features = Voxelization::features of every frame, in frame order
  std::vector<std::int64_t> row_offsets;  // frames + 1 entries
};

// `options` picks the dtype and device of the features (coordinates follow the device).
VoxelBatch make_voxel_batch(const std::vector<const Voxelization*>& frames, const at::TensorOptions& options, EngineOptions engine = {});

// Per-point rows from per-voxel rows through Voxelization::point_to_voxel: [points, C], zero for dropped points.
// `voxel_features` may be the whole batch's output; `row_offset` is the frame's first row in it.
at::Tensor voxel_to_point_features(const at::Tensor& voxel_features, const Voxelization& frame, std::int64_t row_offset = 0);

}  // namespace psa::trainer
