#include "psa/common/point_cloud.hpp"

#include <cmath>

#include "psa/common/error.hpp"

namespace psa {

void PointCloud::reserve(std::size_t n) {
  x.reserve(n);
  y.reserve(n);
  z.reserve(n);
  intensity.reserve(n);
}

void PointCloud::resize(std::size_t n) {
  x.resize(n);
  y.resize(n);
  z.resize(n);
  intensity.resize(n);
  if (has_ring()) ring.resize(n);
  if (has_time()) time.resize(n);
}

void PointCloud::clear() {
  x.clear();
  y.clear();
  z.clear();
  intensity.clear();
  ring.clear();
  time.clear();
}

void PointCloud::push_back(float px, float py, float pz, float pi) {
  x.push_back(px);
  y.push_back(py);
  z.push_back(pz);
  intensity.push_back(pi);
}

bool PointCloud::is_finite(std::size_t i) const {
  return std::isfinite(x[i]) && std::isfinite(y[i]) && std::isfinite(z[i]) && std::isfinite(intensity[i]);
}

std::size_t PointCloud::count_nonfinite() const {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < size(); ++i) bad += is_finite(i) ? 0 : 1;
  return bad;
}

void PointCloud::check_consistent() const {
  const std::size_t n = x.size();
  check_per_point_size(y.size(), n, "y");
  check_per_point_size(z.size(), n, "z");
  check_per_point_size(intensity.size(), n, "intensity");
  if (has_ring()) check_per_point_size(ring.size(), n, "ring");
  if (has_time()) check_per_point_size(time.size(), n, "time");
}

void check_per_point_size(std::size_t entries, std::size_t points, const std::string& what) {
  if (entries != points) {
    throw Error(what + " has " + std::to_string(entries) + " entries, cloud has " + std::to_string(points) +
                " points");
  }
}

}  // namespace psa
