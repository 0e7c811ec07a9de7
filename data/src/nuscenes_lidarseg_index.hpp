#pragma once
// Private: finds the lidarseg label file of a nuScenes LIDAR_TOP sample.
//
// lidarseg files are named by sample_data token, not by the point file name, so the join goes through the
// version's tables when they exist (<dataroot>/<version>/sample_data.json + lidarseg.json). Without tables
// (hand-made or converted trees) a file <point stem>_lidarseg.bin in lidarseg/<version>/ matches by name.
#include <filesystem>
#include <map>
#include <optional>
#include <string>

namespace psa::data::detail {

class NuscenesLidarsegIndex {
 public:
  // `version` empty: every folder under <dataroot>/lidarseg/.
  NuscenesLidarsegIndex(const std::filesystem::path& dataroot, const std::string& version);

  // The label file of a point file, or an empty path when there is none.
  std::filesystem::path find(const std::filesystem::path& points) const;

 private:
  void add_tables(const std::filesystem::path& dataroot, const std::string& version);
  std::map<std::string, std::filesystem::path> by_point_file_name_;  // "<name>.pcd.bin" -> label file (tables)
  std::map<std::string, std::filesystem::path> by_stem_;             // "<name>" -> "<name>_lidarseg.bin"
};

// The nuScenes dataroot of a point file in <dataroot>/samples/LIDAR_TOP/ (possibly "" for a relative path),
// or nullopt for a file elsewhere.
std::optional<std::filesystem::path> nuscenes_dataroot_of(const std::filesystem::path& points);

}  // namespace psa::data::detail
