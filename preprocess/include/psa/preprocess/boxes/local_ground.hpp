#pragma once
// The ground height under a cluster, from the ground points of its cluster cache: the mean z of the k
// ground points nearest (in 3-D) to the cluster's lowest point, as the PSA-SSL reference does with an
// Open3D KD-tree (k = 20). A local estimate follows slopes and kerbs that a single global plane
// (MODEST's RANSAC) does not.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>

#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/point_cloud.hpp"

namespace psa::preprocess {

struct LocalGroundParams {
  int neighbours = 20;  // ground points averaged (reference: 20)

  void validate() const;  // psa::UsageError naming the offending value
};

class LocalGround {
 public:
  // Indexes the points labelled `ground_label` (the cluster cache's -2) that have finite coordinates.
  // Throws psa::Error when labels and cloud differ in size (message carries both numbers).
  LocalGround(const PointCloud& cloud, std::span<const std::int32_t> labels, const LocalGroundParams& params = {},
              std::int32_t ground_label = cache::kGroundLabel);
  ~LocalGround();
  LocalGround(LocalGround&&) noexcept;
  LocalGround& operator=(LocalGround&&) noexcept;

  std::size_t size() const;  // indexed ground points
  bool empty() const { return size() == 0; }

  // Mean z of the nearest min(k, size()) ground points to (x, y, z); nullopt when there is no ground.
  // Uses scratch buffers: one LocalGround per thread.
  std::optional<double> height_near(float x, float y, float z) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace psa::preprocess
