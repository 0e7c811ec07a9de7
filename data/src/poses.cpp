#include "psa/data/poses.hpp"

#include <cctype>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>

#include "input_file.hpp"
#include "psa/common/error.hpp"
#include "text_fields.hpp"

namespace psa::data {

namespace fs = std::filesystem;

namespace {

// [R | t] from 12 row-major numbers; `where` names the line in errors.
Eigen::Isometry3d pose_from_numbers(const std::vector<double>& v, const std::string& where, const std::string& source) {
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) r(row, col) = v[static_cast<std::size_t>(row * 4 + col)];
    t(row) = v[static_cast<std::size_t>(row * 4 + 3)];
  }
  // The files print 6-9 significant digits: a rotation is orthonormal to about 1e-7, a scaled or sheared matrix
  // (the usual sign of a wrong file, e.g. a projection matrix) is far off.
  const double off = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(off < 1e-6) || !(r.determinant() > 0))
    throw Error(where + ": the 3 x 3 part is not a rotation (|R^T R - I| = " + std::to_string(off) + ", det " + std::to_string(r.determinant()) + ")",
                {source, ""});
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = r;
  pose.translation() = t;
  return pose;
}

std::vector<double> numbers_of(const std::vector<std::string_view>& fields, const std::string& where, const std::string& source) {
  std::vector<double> values;
  for (const std::string_view field : fields) {
    const auto v = detail::to_number(field);
    if (!v || !std::isfinite(*v)) throw Error(where + ": '" + std::string(field.substr(0, 40)) + "' is not a finite number", {source, ""});
    values.push_back(*v);
  }
  return values;
}

bool written_by_psa_synth(const fs::path& sequence_dir) {
  const fs::path meta = sequence_dir / "meta.json";
  std::error_code ec;
  if (!fs::is_regular_file(meta, ec)) return false;
  try {
    const auto j = nlohmann::json::parse(detail::read_input_file(meta));
    return j.is_object() && j.value("generator", std::string()) == "psa-synth";
  } catch (const std::exception&) {
    return false;
  }
}

std::size_t scan_count(const fs::path& velodyne) {
  std::size_t n = 0;
  std::error_code ec;
  for (fs::directory_iterator it(velodyne, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().extension() == ".bin" && it->is_regular_file()) ++n;
  return n;
}

}  // namespace

std::vector<Eigen::Isometry3d> parse_kitti_poses(std::string_view text, const std::string& source) {
  std::vector<Eigen::Isometry3d> poses;
  detail::for_each_line(text, [&](std::string_view line, int number) {
    const auto fields = detail::split_fields(line);
    if (fields.empty()) return;
    const std::string where = "line " + std::to_string(number);
    if (fields.size() != 12)
      throw Error(where + ": " + std::to_string(fields.size()) + " numbers, expected 12 (a 3 x 4 row-major pose)", {source, ""});
    poses.push_back(pose_from_numbers(numbers_of(fields, where, source), where, source));
  });
  return poses;
}

std::vector<Eigen::Isometry3d> read_kitti_poses(const fs::path& poses_txt) { return parse_kitti_poses(detail::read_input_file(poses_txt), poses_txt.string()); }

Eigen::Isometry3d parse_velo_to_cam(std::string_view text, const std::string& source) {
  std::optional<Eigen::Isometry3d> found;
  std::string keys;
  detail::for_each_line(text, [&](std::string_view line, int number) {
    const std::size_t colon = line.find(':');
    if (colon == std::string_view::npos) return;
    const auto key = detail::split_fields(line.substr(0, colon));
    if (key.size() != 1) return;
    keys += (keys.empty() ? "" : ", ") + std::string(key[0]);
    if (key[0] != "Tr" && key[0] != "Tr_velo_to_cam") return;
    const std::string where = std::string(key[0]) + " (line " + std::to_string(number) + ")";
    const auto fields = detail::split_fields(line.substr(colon + 1));
    if (fields.size() != 12) throw Error(where + " has " + std::to_string(fields.size()) + " numbers, expected 12", {source, ""});
    found = pose_from_numbers(numbers_of(fields, where, source), where, source);
  });
  if (!found) throw Error("no Tr (LiDAR -> camera 0) in the calibration (keys: " + (keys.empty() ? std::string("none") : keys) + ")", {source, ""});
  return *found;
}

Eigen::Isometry3d read_velo_to_cam(const fs::path& calib_txt) { return parse_velo_to_cam(detail::read_input_file(calib_txt), calib_txt.string()); }

std::vector<Eigen::Isometry3d> camera_poses_to_lidar(const std::vector<Eigen::Isometry3d>& camera_poses, const Eigen::Isometry3d& velo_to_cam) {
  const Eigen::Isometry3d cam_to_velo = velo_to_cam.inverse();
  std::vector<Eigen::Isometry3d> out;
  out.reserve(camera_poses.size());
  for (const Eigen::Isometry3d& p : camera_poses) out.push_back(cam_to_velo * p * velo_to_cam);
  return out;
}

SequencePoses read_sequence_poses(const fs::path& sequence_dir) {
  SequencePoses s;
  s.dir = sequence_dir;
  const fs::path poses_txt = sequence_dir / "poses.txt", calib_txt = sequence_dir / "calib.txt";
  std::error_code ec;
  if (!fs::is_regular_file(poses_txt, ec)) throw Error("the sequence has no poses.txt", {poses_txt.string(), ""});
  std::vector<Eigen::Isometry3d> poses = read_kitti_poses(poses_txt);
  if (fs::is_regular_file(calib_txt, ec)) {
    s.lidar = camera_poses_to_lidar(poses, read_velo_to_cam(calib_txt));
  } else if (written_by_psa_synth(sequence_dir)) {
    s.lidar = std::move(poses);
    s.from_camera = false;
  } else {
    throw Error("the sequence has poses.txt but no calib.txt: its Tr (LiDAR -> camera) is needed to turn the camera poses into LiDAR poses",
                {calib_txt.string(), ""});
  }
  const std::size_t scans = scan_count(sequence_dir / "velodyne");
  if (s.lidar.size() != scans)
    throw Error("poses.txt has " + std::to_string(s.lidar.size()) + " poses, velodyne/ has " + std::to_string(scans) + " scans", {poses_txt.string(), ""});
  return s;
}

std::optional<SequencePosition> sequence_position(const FrameRef& frame) {
  const fs::path folder = frame.points.parent_path();
  if (folder.filename() != "velodyne" || frame.points.extension() != ".bin") return std::nullopt;
  const std::string stem = frame.points.stem().string();
  if (stem.empty() || stem.size() > 9) return std::nullopt;
  for (const char c : stem)
    if (!std::isdigit(static_cast<unsigned char>(c))) return std::nullopt;
  return SequencePosition{folder.parent_path(), static_cast<std::size_t>(std::stoul(stem))};
}

std::vector<std::optional<Eigen::Isometry3d>> frame_poses(const std::vector<FrameRef>& frames, bool required) {
  std::map<fs::path, std::optional<SequencePoses>> sequences;
  std::vector<std::optional<Eigen::Isometry3d>> out(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto position = sequence_position(frames[i]);
    if (!position) {
      if (required) throw Error("the frame is not in a sequences/XX/velodyne/NNNNNN.bin layout, so it has no pose", {frames[i].points.string(), frames[i].id});
      continue;
    }
    auto it = sequences.find(position->sequence_dir);
    if (it == sequences.end()) {
      std::error_code ec;
      const bool has_poses = fs::is_regular_file(position->sequence_dir / "poses.txt", ec);
      if (!has_poses && required) throw Error("the frame's sequence has no poses.txt", {(position->sequence_dir / "poses.txt").string(), frames[i].id});
      it = sequences.emplace(position->sequence_dir, has_poses ? std::optional<SequencePoses>(read_sequence_poses(position->sequence_dir)) : std::nullopt).first;
    }
    if (!it->second) continue;
    if (position->index >= it->second->lidar.size())
      throw Error("scan " + std::to_string(position->index) + " has no pose (poses.txt has " + std::to_string(it->second->lidar.size()) + ")",
                  {frames[i].points.string(), frames[i].id});
    out[i] = it->second->lidar[position->index];
  }
  return out;
}

}  // namespace psa::data
