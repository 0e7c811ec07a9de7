#include "psa/data/kitti.hpp"

#include <bit>
#include <cstring>
#include <string>

#include "input_file.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

static_assert(std::endian::native == std::endian::little, "readers assume a little-endian host");

namespace psa::data {
namespace {
constexpr std::size_t kPointRecord = 4 * sizeof(float);
}  // namespace

PointCloud read_kitti_bin(const std::filesystem::path& path) {
  const std::string bytes = detail::read_input_file(path);
  const std::size_t n =
      detail::record_count(bytes.size(), kPointRecord, path, "float32 x, y, z, intensity per point", "a KITTI .bin");
  PointCloud c;
  c.resize(n);
  const char* p = bytes.data();
  for (std::size_t i = 0; i < n; ++i, p += kPointRecord) {
    float v[4];
    std::memcpy(v, p, kPointRecord);
    c.x[i] = v[0];
    c.y[i] = v[1];
    c.z[i] = v[2];
    c.intensity[i] = v[3];
  }
  return c;
}

void write_kitti_bin(const std::filesystem::path& path, const PointCloud& cloud) {
  cloud.check_consistent();
  std::string bytes(cloud.size() * kPointRecord, '\0');
  char* p = bytes.data();
  for (std::size_t i = 0; i < cloud.size(); ++i, p += kPointRecord) {
    const float v[4] = {cloud.x[i], cloud.y[i], cloud.z[i], cloud.intensity[i]};
    std::memcpy(p, v, kPointRecord);
  }
  write_file_atomic(path, bytes);
}

std::vector<std::uint32_t> read_semantickitti_labels(const std::filesystem::path& path, std::int64_t expected_points) {
  const std::string bytes = detail::read_input_file(path);
  const std::size_t n =
      detail::record_count(bytes.size(), sizeof(std::uint32_t), path, "one uint32 per point", "a .label file");
  if (expected_points >= 0 && n != static_cast<std::size_t>(expected_points))
    throw Error(
        "labels has " + std::to_string(n) + " entries, cloud has " + std::to_string(expected_points) + " points",
        {path.string(), ""});
  std::vector<std::uint32_t> labels(n);
  if (n) std::memcpy(labels.data(), bytes.data(), bytes.size());
  return labels;
}

void write_semantickitti_labels(const std::filesystem::path& path, const std::vector<std::uint32_t>& labels) {
  write_file_atomic(path, labels.data(), labels.size() * sizeof(std::uint32_t));
}

}  // namespace psa::data
