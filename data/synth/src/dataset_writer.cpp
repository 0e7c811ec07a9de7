#include "psa/synth/dataset_writer.hpp"

#include <atomic>
#include <cstdio>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/kitti_object.hpp"

namespace psa::synth {
namespace fs = std::filesystem;

std::string sequence_name(int sequence) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%02d", sequence);
  return buf;
}

std::string frame_name(int frame) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", frame);
  return buf;
}

std::string kitti_frame_id(int sequence, int frame, int frames_per_sequence) {
  return frame_name(sequence * frames_per_sequence + frame);
}

namespace {

// Stream ids for derive_seed, so scenes and frames never share a random stream.
constexpr std::uint64_t kSceneStream = 0x5343454e45ULL;   // "SCENE"
constexpr std::uint64_t kFrameStream = 0x4652414d45ULL;   // "FRAME"

void validate(const DatasetOptions& o) {
  if (o.out.empty()) throw UsageError("--out is required: the folder to write the dataset into");
  if (o.sequences < 1) throw UsageError("--sequences must be at least 1, got " + std::to_string(o.sequences));
  if (o.frames < 1) throw UsageError("--frames must be at least 1, got " + std::to_string(o.frames));
  if (o.frames > 999999) throw UsageError("--frames must be at most 999999, got " + std::to_string(o.frames));
  if (o.first_sequence < 0 || o.first_sequence + o.sequences > 10000)
    throw UsageError("sequences " + std::to_string(o.first_sequence) + ".." +
                     std::to_string(o.first_sequence + o.sequences - 1) + " must lie in 0..9999");
  if (o.jobs < 1) throw UsageError("jobs must be at least 1, got " + std::to_string(o.jobs));
  validate(o.scene);
}

void make_dir(const fs::path& p) {
  std::error_code ec;
  fs::create_directories(p, ec);
  if (ec || !fs::is_directory(p))
    throw Error("cannot create output folder: " + (ec ? ec.message() : std::string("not a directory")), {p.string(), ""});
}

std::string poses_text(const Scene& scene, const data::SensorModel& sensor, int frames) {
  std::string out;
  char line[256];
  for (int f = 0; f < frames; ++f) {
    const SensorPose p = scene.pose_at(f / sensor.frame_rate_hz);
    const double c = std::cos(p.yaw), s = std::sin(p.yaw);
    std::snprintf(line, sizeof line, "%.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e %.9e\n", c, -s, 0.0, p.x, s,
                  c, 0.0, p.y, 0.0, 0.0, 1.0, p.z);
    out += line;
  }
  return out;
}

nlohmann::ordered_json meta_json(const DatasetOptions& o, const data::SensorModel& sensor, int sequence,
                                 std::uint64_t scene_seed, const Scene& scene) {
  nlohmann::ordered_json m;
  m["generator"] = "psa-synth";
  m["version"] = cli::version_string();
  m["sequence"] = sequence_name(sequence);
  m["frames"] = o.frames;
  m["sensor"] = sensor.short_name;
  m["sensor_name"] = sensor.name;
  m["sensor_height_m"] = sensor.height_m;
  m["channels"] = sensor.channels;
  m["columns"] = sensor.columns;
  m["frame_interval_s"] = 1.0 / sensor.frame_rate_hz;
  m["seed"] = o.seed;
  m["scene_seed"] = scene_seed;
  m["ego_speed_mps"] = scene.ego.speed;
  m["objects"] = scene.objects.size();
  m["intensity_scale"] = sensor.intensity.scale;
  m["labels"] = "SemanticKITTI raw ids in the low 16 bits, per-sequence instance ids in the high 16 bits";
  m["box_convention"] = "center=geometric centre, lwh=[length along yaw, width, height], yaw about +z from +x";
  m["scene_params"] = {
      {"ego_speed_min", o.scene.ego_speed_min}, {"ego_speed_max", o.scene.ego_speed_max},
      {"max_slope", o.scene.max_slope}, {"max_cross_slope", o.scene.max_cross_slope},
      {"max_curvature", o.scene.max_curvature}, {"parked_fill", o.scene.parked_fill},
      {"moving_vehicles_per_100m", o.scene.moving_vehicles_per_100m},
      {"heavy_vehicle_share", o.scene.heavy_vehicle_share}, {"pedestrians_per_100m", o.scene.pedestrians_per_100m},
      {"cyclists_per_100m", o.scene.cyclists_per_100m}, {"bicycle_racks_per_100m", o.scene.bicycle_racks_per_100m},
      {"tree_spacing_m", o.scene.tree_spacing_m}, {"pole_spacing_m", o.scene.pole_spacing_m},
      {"sign_spacing_m", o.scene.sign_spacing_m}, {"bushes_per_100m", o.scene.bushes_per_100m},
      {"building_fill", o.scene.building_fill}, {"side_street_probability", o.scene.side_street_probability},
      {"street_end_probability", o.scene.street_end_probability}};
  m["render_params"] = {{"reflection_rate", o.render.reflection_rate}, {"floating_rate", o.render.floating_rate}};
  return m;
}

// Scenes are cheap next to rendering, so they are built up front (with each sequence's folders, meta.json and
// poses.txt); workers then share them read-only.
std::vector<Scene> build_scenes(const DatasetOptions& o, const data::SensorModel& sensor) {
  std::vector<Scene> scenes;
  scenes.reserve(static_cast<std::size_t>(o.sequences));
  for (int s = 0; s < o.sequences; ++s) {
    const int seq = o.first_sequence + s;
    const std::uint64_t scene_seed = derive_seed(o.seed, kSceneStream, static_cast<std::uint64_t>(seq));
    Rng rng(scene_seed);
    scenes.push_back(generate_scene(o.scene, sensor, o.frames, rng));
    const fs::path dir = o.out / "sequences" / sequence_name(seq);
    for (const char* sub : {"velodyne", "labels", "boxes"}) make_dir(dir / sub);
    if (o.kitti)
      for (const char* sub : {"velodyne", "label_2", "calib"}) make_dir(o.out / "kitti" / "training" / sub);
    write_file_atomic(dir / "meta.json", meta_json(o, sensor, seq, scene_seed, scenes.back()).dump(1) + "\n");
    write_file_atomic(dir / "poses.txt", poses_text(scenes.back(), sensor, o.frames));
  }
  return scenes;
}

// One frame's files; the KITTI layout's label and calib before its scan, so a velodyne file present means the
// KITTI frame is complete (and the SemanticKITTI .bin comes after its .label and .json for the same reason).
RenderedFrame write_frame(const DatasetOptions& o, const Scene& scene, const data::SensorModel& sensor, const data::KittiCalib& calib, int seq, int f) {
  Rng rng(derive_seed(o.seed, kFrameStream, static_cast<std::uint64_t>(seq), static_cast<std::uint64_t>(f)));
  RenderedFrame frame = render_frame(scene, sensor, f / sensor.frame_rate_hz, o.render, rng);
  const fs::path dir = o.out / "sequences" / sequence_name(seq);
  data::write_semantickitti_labels(dir / "labels" / (frame_name(f) + ".label"), frame.labels);
  data::write_boxes_json(dir / "boxes" / (frame_name(f) + ".json"), frame.boxes,
                         {{"frame", sequence_name(seq) + "/" + frame_name(f)}, {"sensor", sensor.short_name}});
  data::write_kitti_bin(dir / "velodyne" / (frame_name(f) + ".bin"), frame.cloud);
  if (o.kitti) {
    const fs::path kitti = o.out / "kitti" / "training";
    const std::string id = kitti_frame_id(seq, f, o.frames);
    data::write_kitti_label(kitti / "label_2" / (id + ".txt"), kitti_objects_for_frame(frame.cloud, frame.labels, frame.boxes, calib, o.kitti_params));
    write_file_atomic(kitti / "calib" / (id + ".txt"), data::kitti_calib_to_text(calib));
    data::write_kitti_bin(kitti / "velodyne" / (id + ".bin"), frame.cloud);
  }
  return frame;
}

// The KITTI layout's frames.txt (NNNNNN XX/NNNNNN) and ImageSets/train.txt.
void write_kitti_lists(const DatasetOptions& o) {
  std::string mapping, ids;
  for (int s = 0; s < o.sequences; ++s)
    for (int f = 0; f < o.frames; ++f) {
      const int seq = o.first_sequence + s;
      const std::string id = kitti_frame_id(seq, f, o.frames);
      mapping += id + " " + sequence_name(seq) + "/" + frame_name(f) + "\n";
      ids += id + "\n";
    }
  write_file_atomic(o.out / "kitti" / "training" / "frames.txt", mapping);
  make_dir(o.out / "kitti" / "ImageSets");
  write_file_atomic(o.out / "kitti" / "ImageSets" / "train.txt", ids);
}

}  // namespace

DatasetSummary write_dataset(const DatasetOptions& o, const std::function<void()>& on_frame) {
  validate(o);
  const data::SensorModel& sensor = data::sensor_by_name(o.sensor);
  make_dir(o.out / "sequences");
  const std::vector<Scene> scenes = build_scenes(o, sensor);
  const data::KittiCalib calib = virtual_kitti_calib();
  if (o.kitti) o.kitti_params.validate();
  const std::size_t total = static_cast<std::size_t>(o.sequences) * static_cast<std::size_t>(o.frames);
  std::atomic<std::size_t> next{0}, points{0}, boxes{0}, written{0};
  std::atomic<bool> failed{false};
  std::exception_ptr first_error;
  std::mutex error_mutex;
  auto worker = [&] {
    for (;;) {
      const std::size_t task = next.fetch_add(1);
      if (task >= total || failed) return;
      const int s = static_cast<int>(task / static_cast<std::size_t>(o.frames));
      const int f = static_cast<int>(task % static_cast<std::size_t>(o.frames));
      const int seq = o.first_sequence + s;
      try {
        const RenderedFrame frame = write_frame(o, scenes[static_cast<std::size_t>(s)], sensor, calib, seq, f);
        points += frame.cloud.size();
        boxes += frame.boxes.size();
        ++written;
        if (on_frame) on_frame();
      } catch (const Error& e) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!first_error) first_error = std::make_exception_ptr(e.with_context({"", sequence_name(seq) + "/" + frame_name(f)}));
        failed = true;
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!first_error) first_error = std::current_exception();
        failed = true;
      }
    }
  };
  const int threads = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(o.jobs), total));
  if (threads <= 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int i = 0; i < threads; ++i) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }
  if (first_error) std::rethrow_exception(first_error);
  if (o.kitti) write_kitti_lists(o);
  return {written.load(), points.load(), boxes.load()};
}

}  // namespace psa::synth
