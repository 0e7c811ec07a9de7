#include "psa/data/dataset.hpp"

#include <algorithm>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <set>

#include "nuscenes_lidarseg_index.hpp"
#include "psa/common/error.hpp"
#include "psa/data/ring_sidecar.hpp"

namespace psa::data {
namespace fs = std::filesystem;
namespace {

bool allows_kitti_layout(FrameFormat f) {
  return f == FrameFormat::automatic || f == FrameFormat::semantickitti || f == FrameFormat::kitti;
}
bool allows_nuscenes_layout(FrameFormat f) { return f == FrameFormat::automatic || f == FrameFormat::nuscenes; }

std::vector<fs::path> sorted_entries(const fs::path& dir, bool want_directories) {
  std::vector<fs::path> out;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw Error("cannot list folder: " + ec.message(), {dir.string(), ""});
  for (fs::directory_iterator end; it != end; it.increment(ec)) {
    if (ec) throw Error("cannot list folder: " + ec.message(), {dir.string(), ""});
    std::error_code type_ec;
    const bool is_dir = it->is_directory(type_ec);
    if (type_ec) continue;  // a dangling link: not a frame, not a folder
    if (is_dir == want_directories && (is_dir || it->is_regular_file(type_ec))) out.push_back(it->path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<fs::path> point_files_in(const fs::path& dir, FrameFormat format) {
  std::vector<fs::path> files;
  for (const fs::path& p : sorted_entries(dir, false))
    if (is_point_file_name(p, format)) files.push_back(p);
  return files;
}

// The first of <labels_dir>/<id>.label|.npy|.bin that exists.
fs::path label_in_dir(const fs::path& labels_dir, const std::string& id) {
  for (const char* ext : {".label", ".npy", ".bin"}) {
    fs::path p = labels_dir / (id + ext);
    if (fs::is_regular_file(p)) return p;
  }
  return {};
}

// Builds FrameRefs from point files, remembering one lidarseg index per nuScenes dataroot so that a list of
// thousands of samples parses the tables once.
class FrameRefBuilder {
 public:
  explicit FrameRefBuilder(const DiscoveryParams& params) : params_(params) {}

  // `id` empty: derive it from the layout.
  FrameRef build(const fs::path& points, std::string id = {}) {
    FrameRef ref;
    ref.points = points;
    const FrameFormat implied = format_from_file_name(points);
    const FrameFormat reader = params_.format == FrameFormat::automatic ? implied : params_.format;
    const fs::path parent = points.parent_path();
    const bool in_velodyne = parent.filename() == "velodyne";
    if (id.empty()) {
      id = frame_stem(points);
      const fs::path sequence = parent.parent_path();
      if (in_velodyne && sequence.parent_path().filename() == "sequences") id = sequence.filename().string() + "/" + id;
    }
    ref.id = std::move(id);

    if (!params_.labels_dir.empty()) {
      ref.labels = label_in_dir(params_.labels_dir, ref.id);
    } else if (params_.format == FrameFormat::semantickitti ||
               (params_.format == FrameFormat::automatic && implied == FrameFormat::kitti)) {
      const fs::path stem = frame_stem(points) + ".label";
      const fs::path candidate = in_velodyne ? parent.parent_path() / "labels" / stem : parent / stem;
      if (fs::is_regular_file(candidate)) ref.labels = candidate;
    } else if (reader == FrameFormat::nuscenes) {
      ref.labels = lidarseg_of(points);
    }
    // kitti ignores label files on purpose: it means "points only".
    if (fs::path rings = ring_sidecar_path(points); fs::is_regular_file(rings)) ref.rings = rings;

    ref.format = reader;
    if (ref.format == FrameFormat::kitti && !ref.labels.empty()) ref.format = FrameFormat::semantickitti;
    return ref;
  }

 private:
  fs::path lidarseg_of(const fs::path& points) {
    const std::optional<fs::path> dataroot = detail::nuscenes_dataroot_of(points);
    if (dataroot) {
      auto& index = indexes_[*dataroot];
      if (!index) index = std::make_unique<detail::NuscenesLidarsegIndex>(*dataroot, params_.nuscenes_version);
      if (fs::path p = index->find(points); !p.empty()) return p;
      return {};
    }
    // Outside a dataroot: a sibling "<stem>_lidarseg.bin".
    fs::path sibling = points.parent_path() / (frame_stem(points) + "_lidarseg.bin");
    return fs::is_regular_file(sibling) ? sibling : fs::path();
  }

  const DiscoveryParams& params_;
  std::map<fs::path, std::unique_ptr<detail::NuscenesLidarsegIndex>> indexes_;
};

// SemanticKITTI: the folders XX that hold XX/velodyne, for `dir` = dataset root, sequences/ or one sequence.
std::vector<fs::path> kitti_sequence_folders(const fs::path& dir) {
  if (fs::is_directory(dir / "velodyne")) return {dir};
  const fs::path sequences = fs::is_directory(dir / "sequences") ? dir / "sequences" : dir;
  std::vector<fs::path> out;
  for (const fs::path& s : sorted_entries(sequences, true))
    if (fs::is_directory(s / "velodyne")) out.push_back(s);
  return out;
}

std::optional<fs::path> nuscenes_lidar_folder(const fs::path& dir) {
  if (fs::is_directory(dir / "samples" / "LIDAR_TOP")) return dir / "samples" / "LIDAR_TOP";
  if (dir.filename() == "LIDAR_TOP" && dir.parent_path().filename() == "samples") return dir;
  return std::nullopt;
}

std::vector<FrameRef> discover_folder(const fs::path& dir, const DiscoveryParams& params) {
  FrameRefBuilder builder(params);
  std::vector<FrameRef> frames;
  const FrameFormat format = params.format;

  if (allows_kitti_layout(format)) {
    for (const fs::path& sequence : kitti_sequence_folders(dir))
      for (const fs::path& p : point_files_in(sequence / "velodyne", FrameFormat::kitti))
        frames.push_back(builder.build(p));
    if (!frames.empty()) return frames;
  }
  if (allows_nuscenes_layout(format)) {
    if (const auto lidar = nuscenes_lidar_folder(dir)) {
      // Only keyframes live in samples/; sweeps/ has no labels and is left out.
      for (const fs::path& p : point_files_in(*lidar, FrameFormat::nuscenes)) {
        // In auto mode a plain .bin here is not known to be float32x5; an explicit nuscenes format takes it.
        if (format == FrameFormat::automatic && format_from_file_name(p) != FrameFormat::nuscenes) continue;
        frames.push_back(builder.build(p));
      }
      if (!frames.empty()) return frames;
    }
  }
  for (const fs::path& p : point_files_in(dir, format)) frames.push_back(builder.build(p, frame_stem(p)));
  if (!frames.empty()) return frames;
  for (const fs::path& sub : sorted_entries(dir, true))
    for (const fs::path& p : point_files_in(sub, format))
      frames.push_back(builder.build(p, sub.filename().string() + "/" + frame_stem(p)));
  return frames;
}

std::string trim(const std::string& s) {
  const char* space = " \t\r\n\v\f";
  const std::size_t begin = s.find_first_not_of(space);
  if (begin == std::string::npos) return {};
  return s.substr(begin, s.find_last_not_of(space) - begin + 1);
}

}  // namespace

std::vector<FrameRef> discover_frames(const fs::path& path, const DiscoveryParams& params) {
  if (!params.labels_dir.empty() && !fs::is_directory(params.labels_dir))
    throw Error("labels folder does not exist", {params.labels_dir.string(), ""});
  if (path == "-") return read_frame_list(std::cin, "<stdin>", fs::current_path(), params);
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (!fs::exists(status)) throw Error("dataset path does not exist", {path.string(), ""});

  std::vector<FrameRef> frames;
  if (fs::is_directory(status)) {
    frames = discover_folder(path, params);
    if (frames.empty())
      throw Error("no frames found for format " + std::string(format_name(params.format)) +
                      "; looked for SemanticKITTI sequences/XX/velodyne/*.bin, nuScenes samples/LIDAR_TOP/*.pcd.bin, "
                      "and *.bin, *.pcd.bin, *.npy, *.pcd, *.ply in the folder or its subfolders",
                  {path.string(), ""});
  } else if (is_point_file_name(path, params.format)) {
    frames.push_back(frame_ref_for_file(path, params));
  } else {
    std::ifstream in(path);
    if (!in) throw Error("cannot open frame list", {path.string(), ""});
    return read_frame_list(in, path.string(), path.parent_path(), params);
  }
  sort_frames(frames);
  return frames;
}

std::vector<FrameRef> read_frame_list(std::istream& in, const std::string& list_name, const fs::path& base_dir,
                                      const DiscoveryParams& params) {
  FrameRefBuilder builder(params);
  std::vector<FrameRef> frames;
  std::string line;
  for (std::size_t number = 1; std::getline(in, line); ++number) {
    const std::string entry = trim(line);
    if (entry.empty() || entry[0] == '#') continue;
    const std::string where = list_name + ":" + std::to_string(number);
    const fs::path p = fs::path(entry).is_absolute() ? fs::path(entry) : base_dir / entry;
    std::error_code ec;
    const auto status = fs::status(p, ec);
    if (!fs::exists(status)) throw Error("listed frame file does not exist: " + p.string(), {where, ""});
    if (!fs::is_regular_file(status)) throw Error("listed frame is not a regular file: " + p.string(), {where, ""});
    if (!is_point_file_name(p, params.format))
      throw Error((params.format == FrameFormat::automatic
                       ? std::string("listed file is not a point file (*.bin, *.pcd.bin, *.npy, *.pcd, *.ply): ")
                       : "listed file is not a " + std::string(format_name(params.format)) + " point file: ") +
                      p.string(),
                  {where, ""});
    try {
      frames.push_back(builder.build(p));
      check_frame_id(frames.back().id, p.string());
    } catch (const Error& e) {
      throw e.with_context({where, ""});
    }
  }
  if (in.bad()) throw Error("read error", {list_name, ""});
  sort_frames(frames);
  return frames;
}

FrameRef frame_ref_for_file(const fs::path& points, const DiscoveryParams& params) {
  FrameRefBuilder builder(params);
  FrameRef ref = builder.build(points);
  check_frame_id(ref.id, points.string());
  return ref;
}

void check_frame_id(const std::string& id, const std::string& file) {
  const auto bad = [&](const std::string& why) {
    throw Error("frame id '" + id + "' cannot name a cache file: " + why, {file, id});
  };
  if (id.empty()) bad("it is empty");
  if (std::count(id.begin(), id.end(), '/') > 1) bad("it has more than one '/'");
  for (char c : id)
    if (static_cast<unsigned char>(c) < 0x20 || c == '\\' || c == 0x7F) bad("it has a control character or '\\'");
  const std::size_t slash = id.find('/');
  const std::string first = id.substr(0, slash);
  const std::string second = slash == std::string::npos ? std::string("x") : id.substr(slash + 1);
  for (const std::string& part : {first, second})
    if (part.empty() || part == "." || part == "..") bad("it has an empty, '.' or '..' component");
}

void sort_frames(std::vector<FrameRef>& frames) {
  for (const FrameRef& f : frames) check_frame_id(f.id, f.points.string());
  std::sort(frames.begin(), frames.end(),
            [](const FrameRef& a, const FrameRef& b) { return a.id != b.id ? a.id < b.id : a.points < b.points; });
  for (std::size_t i = 1; i < frames.size(); ++i)
    if (frames[i].id == frames[i - 1].id)
      throw Error("duplicate frame id '" + frames[i].id + "': " + frames[i - 1].points.string() + " and " +
                  frames[i].points.string());
}

fs::path cache_path(const fs::path& cache_dir, const std::string& frame_id, std::string_view extension) {
  check_frame_id(frame_id);
  if (!extension.empty() && extension.front() == '.') extension.remove_prefix(1);
  if (extension.empty()) throw Error("cache extension is empty", {"", frame_id});
  return cache_dir / (frame_id + "." + std::string(extension));
}

std::vector<FrameRef> select_frames(const std::vector<FrameRef>& frames, const std::string& list) {
  std::ifstream file;
  std::istream* in = &std::cin;
  if (list != "-") {
    file.open(list);
    if (!file) throw Error("cannot open frame list", {list, ""});
    in = &file;
  }
  std::set<std::string> wanted;
  std::vector<std::string> order;
  for (std::string line; std::getline(*in, line);) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const auto e = line.find_last_not_of(" \t\r");
    wanted.insert(line.substr(b, e - b + 1));
  }
  std::vector<FrameRef> out;
  std::set<std::string> matched;
  for (const auto& f : frames) {
    for (const std::string& key : {f.id, f.points.string(), fs::weakly_canonical(f.points).string()}) {
      if (wanted.count(key)) {
        out.push_back(f);
        matched.insert(key);
        break;
      }
    }
  }
  for (const auto& w : wanted) {
    bool found = matched.count(w) > 0;
    if (!found && fs::exists(w)) {
      const auto c = fs::weakly_canonical(w).string();
      for (const auto& f : out)
        if (fs::weakly_canonical(f.points).string() == c) found = true;
    }
    if (!found) throw UsageError("frame list entry '" + w + "' is not a frame of the dataset", {list, ""});
  }
  return out;
}


}  // namespace psa::data
