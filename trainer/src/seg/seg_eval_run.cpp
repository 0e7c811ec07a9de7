#include "psa/trainer/seg/seg_eval_run.hpp"

#include <torch/nn/module.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/progress.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/seg/confusion_matrix.hpp"
#include "psa/trainer/seg/label_split.hpp"
#include "psa/trainer/seg/predict.hpp"
#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"

namespace psa::trainer::seg {
namespace fs = std::filesystem;
namespace {

// OUT/sequences/XX/predictions/NNNNNN.label for "XX/NNNNNN" (the layout evaluate_semantics.py reads), else
// OUT/predictions/<id>.label.
std::string prediction_label_path(const std::string& out, const std::string& frame_id) {
  const std::string seq = sequence_of(frame_id);
  if (seq.empty()) return (fs::path(out) / "predictions" / (frame_id + ".label")).string();
  return (fs::path(out) / "sequences" / seq / "predictions" / (frame_id.substr(seq.size() + 1) + ".label")).string();
}

void check_options(const SegEvalOptions& o) {
  if (o.model.empty() || o.dataset.empty()) throw UsageError("--model and --dataset are required (or --task detection)");
  if (o.voxel_size < 0) throw UsageError("--voxel-size must be >= 0, got " + std::to_string(o.voxel_size));
  if (o.max_frames < 0) throw UsageError("--max-frames must be >= 0, got " + std::to_string(o.max_frames));
}

// The frames of the split (or the named sequences), at most max_frames of them.
std::vector<data::FrameRef> evaluation_frames(const SegEvalOptions& o) {
  const std::vector<data::FrameRef> all_frames = data::discover_frames(o.dataset);
  std::vector<int> wanted = o.sequences;
  if (wanted.empty() && o.split == "val") wanted = {8};
  if (wanted.empty() && o.split == "train") wanted = {0, 1, 2, 3, 4, 5, 6, 7, 9, 10};
  std::vector<data::FrameRef> frames = filter_sequences(all_frames, wanted);
  if (frames.empty())
    throw UsageError("no frame of " + o.dataset + " is in the '" + o.split + "' split (" + std::to_string(all_frames.size()) +
                     " frames found); try --split all or --sequences");
  if (o.max_frames > 0 && frames.size() > static_cast<std::size_t>(o.max_frames))
    frames.resize(static_cast<std::size_t>(o.max_frames));
  return frames;
}

void write_metrics(const SegEvalOptions& o, const ConfusionMatrix& confusion, const data::LearningMap& map,
                   std::size_t frames, std::size_t points, double seconds) {
  nlohmann::json metrics = nlohmann::json::parse(confusion.to_json(map.class_names()));
  metrics["model"] = fs::absolute(o.model).lexically_normal().string();
  metrics["dataset"] = fs::absolute(o.dataset).lexically_normal().string();
  metrics["learning_map"] = map.dataset();
  metrics["split"] = o.sequences.empty() ? o.split : "sequences";
  metrics["frames"] = frames;
  metrics["frames_points"] = points;
  metrics["seconds"] = seconds;
  write_file_atomic(fs::path(o.out) / "metrics.json", metrics.dump(1) + "\n");
  const std::string text = confusion.to_text(map.class_names());
  write_file_atomic(fs::path(o.out) / "confusion.txt", text);
  std::fputs(text.c_str(), stdout);
  std::printf("frames %zu  points %zu  %.1f s\n", frames, points, seconds);
}

}  // namespace

void evaluate_segmentation(const SegEvalOptions& o) {
  check_options(o);
  keep_freed_memory_for_reuse();
  const c10::Device device = train::resolve_device(o.device);
  set_compute_threads(o.threads);
  SegModel model = load_seg_model(o.model);
  model->to(device);
  model->eval();
  const data::LearningMap& map = data::learning_map(model->config().dataset);
  const std::vector<std::uint32_t> inverse = inverse_learning_map(map);
  const std::vector<data::FrameRef> frames = evaluation_frames(o);

  SegDataParams data;
  if (o.voxel_size > 0) data.voxel.voxel_size = o.voxel_size;
  ConfusionMatrix confusion(map.num_classes(), map.ignore_id());
  Progress progress("eval", frames.size(), progress_mode_for(o.quiet));
  const auto start = std::chrono::steady_clock::now();
  std::size_t points = 0;
  for (const data::FrameRef& ref : frames) {
    const data::Frame frame = data::read_frame(ref);
    SegSample sample;
    try {
      sample = make_eval_sample(frame, map, data);
    } catch (const Error& e) {
      throw e.with_context({ref.points.string(), ref.id});
    }
    const std::vector<std::uint16_t> predicted = predict_points(*model, sample, device, map.ignore_id());
    confusion.add(sample.point_label, predicted);
    points += predicted.size();
    if (o.write_labels) write_file_atomic(prediction_label_path(o.out, ref.id), prediction_label_bytes(predicted, inverse));
    progress.advance();
  }
  progress.finish();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  write_metrics(o, confusion, map, frames.size(), points, seconds);
}

}  // namespace psa::trainer::seg
