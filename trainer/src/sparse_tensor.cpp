#include "psa/trainer/sparse_tensor.hpp"

#include <ATen/ops/from_blob.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/zeros.h>

#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

void check_features(const at::Tensor& features, std::int64_t rows, const c10::Device& device) {
  if (!features.defined()) throw Error("features are an undefined tensor");
  if (features.dim() != 2) throw Error("features must be [N, C], got " + std::to_string(features.dim()) + "-D with sizes " + c10::str(features.sizes()));
  if (features.size(0) != rows)
    throw Error("features have " + std::to_string(features.size(0)) + " rows, the coordinate set has " + std::to_string(rows));
  if (features.device() != device)
    throw Error("features are on " + features.device().str() + ", coordinates on " + device.str());
}

}  // namespace

SparseTensor::SparseTensor(const at::Tensor& coordinates, const at::Tensor& features, EngineOptions options) {
  check_coordinate_tensor(coordinates, "coordinates");
  if (features.defined() && features.dim() >= 1 && features.size(0) != coordinates.size(0))
    throw Error("features have " + std::to_string(features.size(0)) + " rows, coordinates have " + std::to_string(coordinates.size(0)));
  manager_ = std::make_shared<CoordinateManager>(coordinates, options);
  check_features(features, coordinates.size(0), manager_->device());
  features_ = features;
}

SparseTensor::SparseTensor(std::shared_ptr<CoordinateManager> manager, int stride, at::Tensor features)
    : manager_(std::move(manager)), stride_(stride), features_(std::move(features)) {
  if (!manager_) throw Error("sparse tensor without a coordinate manager");
  check_features(features_, manager_->rows(stride_), manager_->device());
}

SparseTensor SparseTensor::with_features(at::Tensor features) const {
  if (!manager_) throw Error("with_features on an empty sparse tensor");
  return SparseTensor(manager_, stride_, std::move(features));
}

at::Tensor SparseTensor::coordinates() const {
  if (!manager_) throw Error("coordinates of an empty sparse tensor");
  return manager_->coordinates(stride_);
}

VoxelBatch make_voxel_batch(const std::vector<const Voxelization*>& frames, const at::TensorOptions& options, EngineOptions engine) {
  VoxelBatch batch;
  batch.row_offsets.push_back(0);
  for (const Voxelization* f : frames) {
    if (!f) throw Error("make_voxel_batch: null frame");
    batch.row_offsets.push_back(batch.row_offsets.back() + f->voxels());
  }
  const std::int64_t rows = batch.row_offsets.back();
  std::vector<std::int32_t> coords(static_cast<std::size_t>(rows * kCoordinateColumns));
  std::vector<float> feats(static_cast<std::size_t>(rows * Voxelization::kFeatureCount));
  for (std::size_t b = 0; b < frames.size(); ++b) {
    const Voxelization& f = *frames[b];
    if (f.coordinates.size() != static_cast<std::size_t>(f.voxels()) * 3 || f.features.size() != static_cast<std::size_t>(f.voxels()) * Voxelization::kFeatureCount)
      throw Error("frame " + std::to_string(b) + ": voxelisation arrays disagree (" + std::to_string(f.voxels()) + " voxels, " +
                  std::to_string(f.coordinates.size()) + " coordinate values, " + std::to_string(f.features.size()) + " feature values)");
    const auto first = static_cast<std::size_t>(batch.row_offsets[b]);
    for (std::int64_t v = 0; v < f.voxels(); ++v) {
      std::int32_t* c = coords.data() + (first + static_cast<std::size_t>(v)) * kCoordinateColumns;
      c[0] = static_cast<std::int32_t>(b);
      for (int a = 0; a < 3; ++a) c[1 + a] = f.coordinates[static_cast<std::size_t>(v) * 3 + static_cast<std::size_t>(a)];
    }
    std::copy(f.features.begin(), f.features.end(), feats.begin() + static_cast<std::ptrdiff_t>(first * Voxelization::kFeatureCount));
  }
  const c10::Device device = options.device();
  const at::Tensor c = at::from_blob(coords.data(), {rows, kCoordinateColumns}, at::TensorOptions().dtype(at::kInt)).clone().to(device);
  const at::Tensor x = at::from_blob(feats.data(), {rows, Voxelization::kFeatureCount}, at::TensorOptions().dtype(at::kFloat))
                           .to(options.dtype().toScalarType())
                           .clone()
                           .to(device);
  batch.tensor = SparseTensor(c, x, engine);
  return batch;
}

at::Tensor voxel_to_point_features(const at::Tensor& voxel_features, const Voxelization& frame, std::int64_t row_offset) {
  if (!voxel_features.defined() || voxel_features.dim() != 2) throw Error("voxel_to_point_features needs [rows, C] voxel features");
  if (row_offset < 0 || row_offset + frame.voxels() > voxel_features.size(0))
    throw Error("frame rows [" + std::to_string(row_offset) + ", " + std::to_string(row_offset + frame.voxels()) + ") exceed the " +
                std::to_string(voxel_features.size(0)) + " voxel rows");
  const auto points = static_cast<std::int64_t>(frame.point_to_voxel.size());
  // Dropped points (-1) read an extra zero row appended below the frame's rows.
  std::vector<std::int64_t> index(frame.point_to_voxel.size());
  for (std::size_t i = 0; i < index.size(); ++i) {
    const std::int64_t v = frame.point_to_voxel[i];
    if (v >= frame.voxels()) throw Error("point " + std::to_string(i) + " maps to voxel " + std::to_string(v) + " of " + std::to_string(frame.voxels()));
    index[i] = v >= 0 ? v : frame.voxels();
  }
  const at::Tensor rows = voxel_features.slice(0, row_offset, row_offset + frame.voxels());
  const at::Tensor padded = at::cat({rows, at::zeros({1, voxel_features.size(1)}, voxel_features.options())}, 0);
  const at::Tensor idx = at::from_blob(index.data(), {points}, at::TensorOptions().dtype(at::kLong)).clone().to(voxel_features.device());
  return padded.index_select(0, idx);
}

}  // namespace psa::trainer
