#include "psa/data/kitti.hpp"

#include <bit>
#include <cstring>
#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

static_assert(std::endian::native == std::endian::little, "readers assume a little-endian host");

namespace psa::data {

PointCloud read_kitti_bin(const std::filesystem::path& path) {
  const std::string bytes = read_file(path);
  constexpr std::size_t kRecord = 4 * sizeof(float);
  if (bytes.size() % kRecord != 0)
    throw Error("file size " + std::to_string(bytes.size()) + " bytes is not a multiple of " +
                    std::to_string(kRecord) + " (float32 x, y, z, intensity per point); truncated or not a KITTI .bin",
                {path.string(), ""});
  const std::size_t n = bytes.size() / kRecord;
  PointCloud c;
  c.resize(n);
  const char* p = bytes.data();
  for (std::size_t i = 0; i < n; ++i, p += kRecord) {
    float v[4];
    std::memcpy(v, p, kRecord);
    c.x[i] = v[0];
    c.y[i] = v[1];
    c.z[i] = v[2];
    c.intensity[i] = v[3];
  }
  return c;
}

void write_kitti_bin(const std::filesystem::path& path, const PointCloud& cloud) {
  cloud.check_consistent();
  std::string bytes(cloud.size() * 16, '\0');
  char* p = bytes.data();
  for (std::size_t i = 0; i < cloud.size(); ++i, p += 16) {
    const float v[4] = {cloud.x[i], cloud.y[i], cloud.z[i], cloud.intensity[i]};
    std::memcpy(p, v, 16);
  }
  write_file_atomic(path, bytes);
}

std::vector<std::uint32_t> read_semantickitti_labels(const std::filesystem::path& path,
                                                     std::int64_t expected_points) {
  const std::string bytes = read_file(path);
  if (bytes.size() % 4 != 0)
    throw Error("file size " + std::to_string(bytes.size()) +
                    " bytes is not a multiple of 4 (one uint32 per point); truncated or not a .label file",
                {path.string(), ""});
  const std::size_t n = bytes.size() / 4;
  if (expected_points >= 0 && n != static_cast<std::size_t>(expected_points))
    throw Error("labels has " + std::to_string(n) + " entries, cloud has " + std::to_string(expected_points) +
                    " points",
                {path.string(), ""});
  std::vector<std::uint32_t> labels(n);
  if (n) std::memcpy(labels.data(), bytes.data(), bytes.size());
  return labels;
}

void write_semantickitti_labels(const std::filesystem::path& path, const std::vector<std::uint32_t>& labels) {
  write_file_atomic(path, labels.data(), labels.size() * sizeof(std::uint32_t));
}

}  // namespace psa::data
