#pragma once
// Waymo per-frame exports as OpenPCDet writes them (waymo_utils.py::save_lidar_points): a .npy of shape (N, 6)
// float32 = x, y, z, intensity, elongation, NLZ flag, in the vehicle frame, all five lidars concatenated.
// Segmentation labels are a .npy with one integer per point.
#include <cstdint>
#include <filesystem>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::data {

struct WaymoPoints {
  PointCloud cloud;               // x, y, z, intensity (columns 0-3)
  std::vector<float> elongation;  // column 4, per point
  std::vector<float> nlz_flag;    // column 5, per point: > 0 inside a no-label zone (OpenPCDet keeps == -1)
};

// Reads an (N, 6) .npy; '<f4' is read as is, '<f8' (and other numeric dtypes) is converted to float32, and
// fortran order is transposed. Any other shape is an error naming the file and the shape.
WaymoPoints read_waymo_npy(const std::filesystem::path& path);
// Writes '<f4' (N, 6) atomically. elongation and nlz_flag may be empty (written as 0 and -1).
void write_waymo_npy(const std::filesystem::path& path, const WaymoPoints& points);

// Reads a per-point label .npy of shape (N,) or (N, 1) and integer dtype; values must lie in 0..65535.
// If expected_points is given, a count mismatch is an error carrying both numbers.
std::vector<std::uint16_t> read_waymo_labels(const std::filesystem::path& path, std::int64_t expected_points = -1);

// True for points OpenPCDet's loader drops (inside a no-label zone).
inline bool in_no_label_zone(float nlz_flag) { return nlz_flag > 0.0f; }

}  // namespace psa::data
