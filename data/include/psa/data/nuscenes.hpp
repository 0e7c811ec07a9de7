#pragma once
// nuScenes frames: LIDAR_TOP `.pcd.bin` (little-endian float32 x, y, z, intensity 0-255, ring index per point)
// and lidarseg `<token>_lidarseg.bin` (one uint8 raw class 0-31 per point).
#include <cstdint>
#include <filesystem>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::data {

// Reads a float32x5 .pcd.bin; the 5th float becomes PointCloud::ring. Throws psa::Error naming the file if its
// size is not a multiple of 20 bytes or a ring value is not an integer in 0..65535 (a ring cannot hold NaN).
// Non-finite x, y, z or intensity values are kept as they are.
PointCloud read_nuscenes_pcd_bin(const std::filesystem::path& path);
// Writes float32x5 atomically; a cloud without rings gets ring 0 for every point.
void write_nuscenes_pcd_bin(const std::filesystem::path& path, const PointCloud& cloud);

// Reads a lidarseg .bin; if expected_points is given, a count mismatch is an error carrying both numbers.
std::vector<std::uint8_t> read_nuscenes_lidarseg(const std::filesystem::path& path, std::int64_t expected_points = -1);
void write_nuscenes_lidarseg(const std::filesystem::path& path, const std::vector<std::uint8_t>& labels);

}  // namespace psa::data
