#include "psa/data/frame_format.hpp"

#include <array>
#include <utility>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::data {
namespace {

constexpr std::array<std::pair<FrameFormat, std::string_view>, 7> kNames = {{
    {FrameFormat::automatic, "auto"},
    {FrameFormat::semantickitti, "semantickitti"},
    {FrameFormat::kitti, "kitti"},
    {FrameFormat::nuscenes, "nuscenes"},
    {FrameFormat::waymo, "waymo"},
    {FrameFormat::pcd, "pcd"},
    {FrameFormat::ply, "ply"},
}};

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

}  // namespace

FrameFormat parse_frame_format(std::string_view name) {
  for (const auto& [format, text] : kNames)
    if (text == name) return format;
  throw UsageError("unknown dataset format '" + std::string(name) + "'; expected one of " + frame_format_choices());
}

std::string_view format_name(FrameFormat format) {
  for (const auto& [f, text] : kNames)
    if (f == format) return text;
  return "?";
}

std::string frame_format_choices() {
  std::string s;
  for (const auto& [format, text] : kNames) {
    if (!s.empty()) s += '|';
    s += text;
  }
  return s;
}

FrameFormat format_from_file_name(const std::filesystem::path& path) {
  const std::string name = path.filename().string();
  if (ends_with(name, ".pcd.bin")) return FrameFormat::nuscenes;
  if (ends_with(name, ".bin")) return FrameFormat::kitti;
  if (ends_with(name, ".npy")) return FrameFormat::waymo;
  if (ends_with(name, ".pcd")) return FrameFormat::pcd;
  if (ends_with(name, ".ply")) return FrameFormat::ply;
  return FrameFormat::automatic;
}

bool is_point_file_name(const std::filesystem::path& path, FrameFormat format) {
  const std::string name = path.filename().string();
  // Hidden files are editors' droppings; atomic-write temporaries are half-written frames of a killed run.
  if (name.empty() || name[0] == '.' || is_atomic_temp_name(path)) return false;
  // nuScenes lidarseg files end in .bin but hold labels; a flat folder of exports keeps them beside the points.
  if (ends_with(name, "_lidarseg.bin")) return false;
  const FrameFormat implied = format_from_file_name(path);
  switch (format) {
    case FrameFormat::automatic:
      return implied != FrameFormat::automatic;
    case FrameFormat::semantickitti:
    case FrameFormat::kitti:
      return implied == FrameFormat::kitti;
    case FrameFormat::nuscenes:
      // An explicit format forces the reader, so a nuScenes sweep renamed to plain .bin qualifies too.
      return implied == FrameFormat::kitti || implied == FrameFormat::nuscenes;
    default:
      return implied == format;
  }
}

std::string frame_stem(const std::filesystem::path& path) {
  const std::string name = path.filename().string();
  if (ends_with(name, ".pcd.bin")) return name.substr(0, name.size() - 8);
  return path.stem().string();
}

}  // namespace psa::data
