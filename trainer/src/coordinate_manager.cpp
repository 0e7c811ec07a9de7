#include "psa/trainer/coordinate_manager.hpp"

#include <ATen/ops/_unique.h>
#include <ATen/ops/cat.h>

#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

CoordinateManager::CoordinateManager(const at::Tensor& coordinates, EngineOptions options)
    : options_(options), device_(coordinates.defined() ? coordinates.device() : c10::Device(c10::kCPU)) {
  check_coordinate_tensor(coordinates, "coordinates");
  if (options_.backend == ComputeBackend::cpu_kernels && !device_.is_cpu())
    throw UsageError("compute backend cpu_kernels needs CPU tensors, coordinates are on " + device_.str());
  const CoordinateBounds bounds = coordinate_bounds(coordinates);
  if (!bounds.empty) {
    for (int i = 0; i < kCoordinateColumns; ++i)
      if (bounds.min[i] < INT32_MIN || bounds.max[i] > INT32_MAX)
        throw Error("coordinate column " + std::to_string(i) + " spans [" + std::to_string(bounds.min[i]) + ", " + std::to_string(bounds.max[i]) +
                    "], outside int32");
    if (bounds.min[0] < 0) throw Error("batch index " + std::to_string(bounds.min[0]) + " is negative");
    batch_size_ = bounds.max[0] + 1;
  }
  Level base;
  base.coordinates = coordinates.to(at::kInt).contiguous();
  // Building the stride-1 lookup now is what rejects duplicate rows at construction.
  base.index = std::make_shared<CoordinateIndex>(build_coordinate_index(base.coordinates, options_.map_method));
  levels_.emplace(1, std::move(base));
}

bool uses_cpu_kernels(const EngineOptions& options, const c10::Device& device) {
  switch (options.backend) {
    case ComputeBackend::cpu_kernels: return true;
    case ComputeBackend::tensor_ops: return false;
    case ComputeBackend::automatic: break;
  }
  return device.is_cpu();
}

bool CoordinateManager::use_cpu_kernels() const { return uses_cpu_kernels(options_, device_); }

bool CoordinateManager::has_stride(int stride) const {
  std::lock_guard lock(mutex_);
  return levels_.count(stride) != 0;
}

at::Tensor CoordinateManager::coordinates(int stride) {
  std::lock_guard lock(mutex_);
  return level_locked(stride).coordinates;
}

std::int64_t CoordinateManager::rows(int stride) {
  std::lock_guard lock(mutex_);
  return level_locked(stride).coordinates.size(0);
}

std::int64_t CoordinateManager::kernel_maps_built() const {
  std::lock_guard lock(mutex_);
  return maps_built_;
}

CoordinateManager::Level& CoordinateManager::level_locked(int stride) {
  if (stride < 1) throw UsageError("tensor stride must be >= 1, got " + std::to_string(stride));
  if (auto it = levels_.find(stride); it != levels_.end()) return it->second;
  // Derive from the coarsest existing level that divides `stride`: floor(floor(c / a) / b) = floor(c / (a b)).
  int source = 1;
  for (const auto& [s, level] : levels_)
    if (s < stride && stride % s == 0) source = s;
  const std::int64_t factor = stride / source;
  const at::Tensor& fine = levels_.at(source).coordinates;
  Level level;
  if (fine.size(0) == 0) {
    level.coordinates = fine.clone();
  } else {
    const at::Tensor scaled = at::cat({fine.slice(1, 0, 1), fine.slice(1, 1).div(factor, "floor")}, 1);
    const KeyPacking packing(coordinate_bounds(scaled));
    const at::Tensor keys = std::get<0>(at::_unique(pack_coordinate_keys(scaled, packing), /*sorted=*/true, /*return_inverse=*/false));
    level.coordinates = unpack_coordinate_keys(keys, packing).contiguous();
  }
  return levels_.emplace(stride, std::move(level)).first->second;
}

const CoordinateIndex& CoordinateManager::index_locked(int stride) {
  Level& level = level_locked(stride);
  if (!level.index) level.index = std::make_shared<CoordinateIndex>(build_coordinate_index(level.coordinates, options_.map_method));
  return *level.index;
}

std::shared_ptr<const KernelMap> CoordinateManager::kernel_map(const KernelMapKey& key) {
  std::lock_guard lock(mutex_);
  if (auto it = maps_.find(key); it != maps_.end()) return it->second;
  if (key.in_stride < 1 || key.out_stride < key.in_stride || key.out_stride % key.in_stride != 0)
    throw UsageError("kernel map from stride " + std::to_string(key.in_stride) + " to stride " + std::to_string(key.out_stride) +
                     ": the output stride must be a multiple of the input stride");
  const CoordinateIndex& in = index_locked(key.in_stride);
  const at::Tensor out = level_locked(key.out_stride).coordinates;
  auto map = std::make_shared<const KernelMap>(build_kernel_map(in, out, key));
  ++maps_built_;
  maps_.emplace(key, map);
  return map;
}

}  // namespace psa::trainer
