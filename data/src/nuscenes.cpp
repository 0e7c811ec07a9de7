#include "psa/data/nuscenes.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>

#include "input_file.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::data {
namespace {
constexpr std::size_t kFloats = 5;
constexpr std::size_t kPointRecord = kFloats * sizeof(float);

std::uint16_t ring_from_float(float value, std::size_t point, const std::filesystem::path& path) {
  if (!(value >= 0.0f && value <= static_cast<float>(std::numeric_limits<std::uint16_t>::max())) ||
      value != std::floor(value)) {
    std::ostringstream msg;
    msg << "point " << point << " has ring value " << value << "; expected an integer in 0..65535";
    throw Error(msg.str(), {path.string(), ""});
  }
  return static_cast<std::uint16_t>(value);
}
}  // namespace

PointCloud read_nuscenes_pcd_bin(const std::filesystem::path& path) {
  const std::string bytes = detail::read_input_file(path);
  const std::size_t n = detail::record_count(bytes.size(), kPointRecord, path,
                                             "float32 x, y, z, intensity, ring per point", "a nuScenes .pcd.bin");
  PointCloud c;
  c.resize(n);
  c.ring.resize(n);
  const char* p = bytes.data();
  for (std::size_t i = 0; i < n; ++i, p += kPointRecord) {
    float v[kFloats];
    std::memcpy(v, p, kPointRecord);
    c.x[i] = v[0];
    c.y[i] = v[1];
    c.z[i] = v[2];
    c.intensity[i] = v[3];
    c.ring[i] = ring_from_float(v[4], i, path);
  }
  return c;
}

void write_nuscenes_pcd_bin(const std::filesystem::path& path, const PointCloud& cloud) {
  cloud.check_consistent();
  std::string bytes(cloud.size() * kPointRecord, '\0');
  char* p = bytes.data();
  for (std::size_t i = 0; i < cloud.size(); ++i, p += kPointRecord) {
    const float ring = cloud.has_ring() ? static_cast<float>(cloud.ring[i]) : 0.0f;
    const float v[kFloats] = {cloud.x[i], cloud.y[i], cloud.z[i], cloud.intensity[i], ring};
    std::memcpy(p, v, kPointRecord);
  }
  write_file_atomic(path, bytes);
}

std::vector<std::uint8_t> read_nuscenes_lidarseg(const std::filesystem::path& path, std::int64_t expected_points) {
  const std::string bytes = detail::read_input_file(path);
  if (expected_points >= 0 && bytes.size() != static_cast<std::size_t>(expected_points))
    throw Error("labels has " + std::to_string(bytes.size()) + " entries, cloud has " +
                    std::to_string(expected_points) + " points",
                {path.string(), ""});
  return std::vector<std::uint8_t>(bytes.begin(), bytes.end());
}

void write_nuscenes_lidarseg(const std::filesystem::path& path, const std::vector<std::uint8_t>& labels) {
  write_file_atomic(path, labels.data(), labels.size());
}

}  // namespace psa::data
