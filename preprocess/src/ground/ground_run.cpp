#include "psa/preprocess/ground/ground_run.hpp"

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/preprocess/ground/ground_eval.hpp"
#include "psa/preprocess/ground/patchworkpp.hpp"

namespace psa::preprocess {

namespace fs = std::filesystem;

namespace {

// The sibling label file a SemanticKITTI-style frame may have: a.bin -> a.label, velodyne/x.bin -> labels/x.label.
fs::path find_labels(const fs::path& points) {
  fs::path same = points;
  same.replace_extension(".label");
  if (fs::exists(same)) return same;
  if (points.parent_path().filename() == "velodyne") {
    fs::path alt = points.parent_path().parent_path() / "labels" / points.filename();
    alt.replace_extension(".label");
    if (fs::exists(alt)) return alt;
  }
  return {};
}

std::vector<std::uint8_t> read_index_mask(const fs::path& file, std::size_t n) {
  const std::string bytes = read_file(file);
  if (bytes.size() % 4) throw Error("size " + std::to_string(bytes.size()) + " is not a multiple of 4", {file.string(), ""});
  std::vector<std::uint8_t> mask(n, 0);
  for (std::size_t k = 0; k < bytes.size(); k += 4) {
    std::int32_t idx;
    std::memcpy(&idx, bytes.data() + k, 4);
    if (idx < 0 || static_cast<std::size_t>(idx) >= n)
      throw Error("index " + std::to_string(idx) + " outside the frame's " + std::to_string(n) + " points",
                  {file.string(), ""});
    mask[idx] = 1;
  }
  return mask;
}


// One text line per frame from its JSON record.
void print_frame_line(const nlohmann::json& j, bool eval) {
  const auto points = j["points"].get<std::size_t>(), ground = j["ground"].get<std::size_t>();
  std::printf("%-28s points %7zu ground %7zu (%5.1f%%) %7.2f ms", j["frame"].get<std::string>().c_str(), points, ground,
              points == 0 ? 0.0 : 100.0 * static_cast<double>(ground) / static_cast<double>(points), j["ms"].get<double>());
  if (eval)
    std::printf("  strict P %.4f R %.4f F1 %.4f  patchwork P %.4f R %.4f F1 %.4f", j["strict"]["P"].get<double>(), j["strict"]["R"].get<double>(),
                j["strict"]["F1"].get<double>(), j["patchwork"]["P"].get<double>(), j["patchwork"]["R"].get<double>(),
                j["patchwork"]["F1"].get<double>());
  if (j.contains("agreement")) std::printf("  agreement %.4f", j["agreement"].get<double>());
  std::printf("\n");
}

void print_summary(const GroundRunOptions& o, const GroundScores& total, std::size_t scored, std::size_t failed, double total_ms) {
  const std::size_t done = o.inputs.size() - failed;
  if (o.json) {
    nlohmann::json s{{"summary", true}, {"frames", done}, {"failed", failed}, {"ms_mean", done ? total_ms / static_cast<double>(done) : 0.0}};
    if (scored) {
      s["strict_F1"] = total.strict.f1();
      s["patchwork_F1"] = total.patchwork.f1();
    }
    std::printf("%s\n", s.dump().c_str());
  } else if (scored) {
    std::printf("overall (%zu frames): strict P %.4f R %.4f F1 %.4f  patchwork P %.4f R %.4f F1 %.4f\n", scored, total.strict.precision(),
                total.strict.recall(), total.strict.f1(), total.patchwork.precision(), total.patchwork.recall(), total.patchwork.f1());
  }
}

}  // namespace

int run_ground_frames(const GroundRunOptions& o, const PatchworkppParams& params) {
  PatchworkPP pw(params);
  pw.set_stateless(o.stateless);
  const auto format = data::parse_frame_format(o.format);
  GroundEvalParams eval_params;
  eval_params.ground_classes = data::learning_map("semantickitti").ground_raw_ids();

  GroundScores total;
  std::size_t failed = 0, scored = 0;
  double total_ms = 0;
  GroundSegmentation seg;
  for (const auto& input : o.inputs) {
    const fs::path path = input;
    try {
      data::FrameRef ref;
      ref.id = data::frame_stem(path);
      ref.points = path;
      ref.format = format;
      if (o.eval) ref.labels = find_labels(path);
      auto frame = data::read_frame(ref);
      for (auto& z : frame.cloud.z) z = static_cast<float>(z + o.z_offset);
      if (o.intensity_scale != 1)
        for (auto& v : frame.cloud.intensity) v = static_cast<float>(v * o.intensity_scale);
      const auto t0 = std::chrono::steady_clock::now();
      pw.estimate(frame.cloud, seg);
      const double ms = psa::ms_since(t0);
      total_ms += ms;
      nlohmann::json j{{"frame", ref.id}, {"file", path.string()}, {"points", frame.cloud.size()},
                       {"ground", seg.ground.size()}, {"nonground", seg.nonground.size()}, {"ms", ms},
                       {"sensor_height", seg.sensor_height_used}};
      std::vector<std::uint8_t> est(frame.cloud.size(), 0);
      for (auto i : seg.ground) est[i] = 1;
      if (o.eval) {
        if (!frame.has_labels()) throw Error("--eval: no SemanticKITTI .label file found beside the frame", {path.string(), ref.id});
        std::vector<std::uint32_t> packed(frame.cloud.size());
        for (std::size_t i = 0; i < packed.size(); ++i) packed[i] = frame.labels->semantic[i];
        const auto s = score_ground(est, packed, frame.cloud.z, eval_params);
        total += s;
        ++scored;
        auto score_json = [](const BinaryScore& b) {
          return nlohmann::json{{"P", b.precision()}, {"R", b.recall()}, {"F1", b.f1()}, {"TP", b.tp},
                                {"est", b.estimated()}, {"gt", b.actual()}};
        };
        j["strict"] = score_json(s.strict);
        j["patchwork"] = score_json(s.patchwork);
      }
      if (!o.reference.empty()) {
        const fs::path rf = fs::path(o.reference) / (ref.id + ".ground.i32");
        j["agreement"] = mask_agreement(est, read_index_mask(rf, frame.cloud.size()));
      }
      if (!o.out_i32.empty()) {
        std::vector<std::int32_t> idx(seg.ground.begin(), seg.ground.end());
        write_file_atomic(fs::path(o.out_i32) / (ref.id + ".ground.i32"), idx.data(), idx.size() * 4);
      }
      if (o.json) {
        std::printf("%s\n", j.dump().c_str());
      } else {
        print_frame_line(j, o.eval);
      }
    } catch (const Error& e) {
      ++failed;
      log::error(e.with_context({path.string(), ""}).what());
    }
  }
  print_summary(o, total, scored, failed, total_ms);
  if (failed) log::error(std::to_string(failed) + " of " + std::to_string(o.inputs.size()) + " frames failed");
  return failed ? 1 : 0;
}

}  // namespace psa::preprocess
