#include "psa/preprocess/boxes/local_ground.hpp"

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <vector>

#include "psa/common/error.hpp"

namespace psa::preprocess {

void LocalGroundParams::validate() const {
  if (neighbours < 1) throw UsageError("local ground neighbours " + std::to_string(neighbours) + " < 1");
}

struct LocalGround::Impl {
  pcl::PointCloud<pcl::PointXYZ>::Ptr ground{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  int k = 20;
  mutable std::vector<int> ids;
  mutable std::vector<float> dist2;
};

LocalGround::LocalGround(const PointCloud& cloud, std::span<const std::int32_t> labels,
                         const LocalGroundParams& params, std::int32_t ground_label)
    : impl_(std::make_unique<Impl>()) {
  params.validate();
  check_per_point_size(labels.size(), cloud.size(), "labels");
  impl_->k = params.neighbours;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] != ground_label) continue;
    const float x = cloud.x[i], y = cloud.y[i], z = cloud.z[i];
    if (std::isfinite(x) && std::isfinite(y) && std::isfinite(z)) impl_->ground->push_back({x, y, z});
  }
  if (!impl_->ground->empty()) impl_->tree.setInputCloud(impl_->ground);
}

LocalGround::~LocalGround() = default;
LocalGround::LocalGround(LocalGround&&) noexcept = default;
LocalGround& LocalGround::operator=(LocalGround&&) noexcept = default;

std::size_t LocalGround::size() const { return impl_->ground->size(); }

std::optional<double> LocalGround::height_near(float x, float y, float z) const {
  if (impl_->ground->empty()) return std::nullopt;
  const int k = static_cast<int>(std::min<std::size_t>(impl_->k, impl_->ground->size()));
  const int found = impl_->tree.nearestKSearch(pcl::PointXYZ(x, y, z), k, impl_->ids, impl_->dist2);
  if (found <= 0) return std::nullopt;
  double sum = 0;
  for (int i = 0; i < found; ++i) sum += (*impl_->ground)[impl_->ids[i]].z;
  return sum / found;
}

}  // namespace psa::preprocess
