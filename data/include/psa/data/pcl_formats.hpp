#pragma once
// PCD and PLY frames through PCL (pcl::io), in the separate library psa_data_pcl so PCL never reaches psa_data's
// users. This header includes no PCL header.
//
// Fields read: x, y, z (required), intensity, ring, time (seconds) or t (nanoseconds, Ouster), and label (uint32,
// SemanticKITTI packing). Any PCL scalar type converts. Missing intensity reads as 0. NaN/Inf points are kept.
// Linking psa_data_pcl registers both formats with read_frame() (frame_reader_registry.hpp).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::data {

struct LabelledCloud {
  PointCloud cloud;                                  // points in file order
  std::optional<std::vector<std::uint32_t>> labels;  // from a 'label' field, when the file has one
};

LabelledCloud read_pcd(const std::filesystem::path& path);
LabelledCloud read_ply(const std::filesystem::path& path);

// Binary PCD / binary little-endian PLY, written atomically: x, y, z, intensity as float32, plus ring (uint16)
// and time (float32 s) when the cloud has them and label (uint32) when `labels` is given.
void write_pcd(const std::filesystem::path& path, const PointCloud& cloud,
               const std::vector<std::uint32_t>* labels = nullptr);
void write_ply(const std::filesystem::path& path, const PointCloud& cloud,
               const std::vector<std::uint32_t>* labels = nullptr);

// Registers the pcd and ply readers with read_frame(). Idempotent; linking psa_data_pcl already does it.
void enable_pcl_formats();

}  // namespace psa::data
