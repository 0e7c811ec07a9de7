#pragma once
// KITTI / SemanticKITTI frames: velodyne/NNNNNN.bin (little-endian float32 x, y, z, remission per point)
// and labels/NNNNNN.label (uint32 per point: semantic id in the low 16 bits, instance id in the high 16).
#include <cstdint>
#include <filesystem>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::data {

// Reads a float32x4 .bin. Throws psa::Error naming the file if it cannot be read or its size is not a
// multiple of 16 bytes. Non-finite values are kept as they are (count them with count_nonfinite()).
PointCloud read_kitti_bin(const std::filesystem::path& path);
// Writes x, y, z, intensity as float32x4, atomically.
void write_kitti_bin(const std::filesystem::path& path, const PointCloud& cloud);

// Reads a .label file; if expected_points is given, a count mismatch is an error carrying both numbers.
std::vector<std::uint32_t> read_semantickitti_labels(const std::filesystem::path& path,
                                                     std::int64_t expected_points = -1);
void write_semantickitti_labels(const std::filesystem::path& path, const std::vector<std::uint32_t>& labels);

inline std::uint16_t semantic_of(std::uint32_t label) { return static_cast<std::uint16_t>(label & 0xFFFFu); }
inline std::uint16_t instance_of(std::uint32_t label) { return static_cast<std::uint16_t>(label >> 16); }
inline std::uint32_t make_label(std::uint16_t semantic, std::uint16_t instance) {
  return static_cast<std::uint32_t>(semantic) | (static_cast<std::uint32_t>(instance) << 16);
}

}  // namespace psa::data
