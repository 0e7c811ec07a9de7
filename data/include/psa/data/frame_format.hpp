#pragma once
// The point-file formats read_frame() understands, and how a format is told from a file name.
#include <filesystem>
#include <string>
#include <string_view>

namespace psa::data {

enum class FrameFormat {
  automatic,      // detect from the file name (and, for .bin, whether a SemanticKITTI label file exists)
  semantickitti,  // float32x4 .bin + optional uint32 .label
  kitti,          // float32x4 .bin, points only (an optional .ring.u16 side file adds rings)
  nuscenes,       // float32x5 .pcd.bin + optional uint8 lidarseg .bin
  waymo,          // (N, 6) float32 .npy + optional per-point label .npy
  pcd,            // PCL .pcd (needs psa_data_pcl linked in)
  ply,            // PLY (needs psa_data_pcl linked in)
};

// "auto|semantickitti|kitti|nuscenes|waymo|pcd|ply"; throws psa::UsageError listing the names otherwise.
FrameFormat parse_frame_format(std::string_view name);
std::string_view format_name(FrameFormat format);
// The valid names joined by '|', for --help texts.
std::string frame_format_choices();

// The format a file name implies: *.pcd.bin -> nuscenes, *.bin -> kitti, *.npy -> waymo, *.pcd, *.ply.
// Returns automatic for any other name. (Whether a .bin has labels is a layout question; see dataset.hpp.)
FrameFormat format_from_file_name(const std::filesystem::path& path);

// True if `path`'s name is a point file that `format` reads: kitti/semantickitti *.bin except *.pcd.bin,
// nuscenes *.pcd.bin and *.bin, waymo *.npy, pcd *.pcd, ply *.ply, automatic any of them. Hidden files,
// atomic-write temporaries and nuScenes label files (*_lidarseg.bin) never are.
bool is_point_file_name(const std::filesystem::path& path, FrameFormat format = FrameFormat::automatic);

// The file name with its frame extension removed: "x.pcd.bin" -> "x", "000001.bin" -> "000001".
std::string frame_stem(const std::filesystem::path& path);

}  // namespace psa::data
