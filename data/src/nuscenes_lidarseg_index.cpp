#include "nuscenes_lidarseg_index.hpp"

#include <algorithm>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <vector>

#include "psa/common/error.hpp"

namespace psa::data::detail {
namespace fs = std::filesystem;
namespace {

constexpr std::string_view kSuffix = "_lidarseg.bin";

std::vector<fs::path> subdirectories(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_directory(ec)) out.push_back(it->path());
  std::sort(out.begin(), out.end());
  return out;
}

// Parses a table, keeping only the entries `keep` accepts: sample_data.json of v1.0-trainval holds millions of
// camera and radar rows we never need.
nlohmann::json parse_table(const fs::path& path, const std::function<bool(const nlohmann::json&)>& keep) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open nuScenes table", {path.string(), ""});
  const nlohmann::json::parser_callback_t filter = [&keep](int depth, nlohmann::json::parse_event_t event,
                                                           nlohmann::json& parsed) {
    if (depth == 1 && event == nlohmann::json::parse_event_t::object_end) return keep(parsed);
    return true;
  };
  try {
    nlohmann::json table = nlohmann::json::parse(in, filter);
    if (!table.is_array()) throw Error("nuScenes table is not a JSON array", {path.string(), ""});
    return table;
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("invalid nuScenes table: ") + e.what(), {path.string(), ""});
  }
}

std::string string_field(const nlohmann::json& row, const char* key) {
  const auto it = row.find(key);
  return it != row.end() && it->is_string() ? it->get<std::string>() : std::string();
}

}  // namespace

NuscenesLidarsegIndex::NuscenesLidarsegIndex(const fs::path& dataroot, const std::string& version) {
  std::vector<fs::path> folders;
  if (!version.empty()) {
    folders.push_back(dataroot / "lidarseg" / version);
    if (!fs::is_directory(folders.back()))
      throw Error("nuScenes lidarseg version folder does not exist", {folders.back().string(), ""});
  } else {
    folders = subdirectories(dataroot / "lidarseg");
  }
  for (const fs::path& folder : folders) {
    std::error_code ec;
    for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (name.size() > kSuffix.size() && name.ends_with(kSuffix))
        by_stem_.emplace(name.substr(0, name.size() - kSuffix.size()), it->path());
    }
    add_tables(dataroot, folder.filename().string());
  }
}

void NuscenesLidarsegIndex::add_tables(const fs::path& dataroot, const std::string& version) {
  const fs::path lidarseg_table = dataroot / version / "lidarseg.json";
  const fs::path sample_data_table = dataroot / version / "sample_data.json";
  if (!fs::is_regular_file(lidarseg_table) || !fs::is_regular_file(sample_data_table)) return;
  std::map<std::string, fs::path> label_of_token;
  for (const auto& row : parse_table(lidarseg_table, [](const nlohmann::json&) { return true; }))
    label_of_token.emplace(string_field(row, "sample_data_token"), dataroot / string_field(row, "filename"));
  const auto is_lidar = [](const nlohmann::json& row) {
    return string_field(row, "filename").find("LIDAR_TOP") != std::string::npos;
  };
  for (const auto& row : parse_table(sample_data_table, is_lidar)) {
    const auto it = label_of_token.find(string_field(row, "token"));
    if (it != label_of_token.end() && fs::is_regular_file(it->second))
      by_point_file_name_.emplace(fs::path(string_field(row, "filename")).filename().string(), it->second);
  }
}

fs::path NuscenesLidarsegIndex::find(const fs::path& points) const {
  const std::string name = points.filename().string();
  if (const auto it = by_point_file_name_.find(name); it != by_point_file_name_.end()) return it->second;
  std::string stem = name;
  for (std::string_view ext : {".pcd.bin", ".bin"}) {
    if (stem.ends_with(ext)) {
      stem.resize(stem.size() - ext.size());
      break;
    }
  }
  if (const auto it = by_stem_.find(stem); it != by_stem_.end()) return it->second;
  return {};
}

std::optional<fs::path> nuscenes_dataroot_of(const fs::path& points) {
  const fs::path lidar_dir = points.parent_path();
  if (lidar_dir.filename() != "LIDAR_TOP" || lidar_dir.parent_path().filename() != "samples") return std::nullopt;
  return lidar_dir.parent_path().parent_path();
}

}  // namespace psa::data::detail
