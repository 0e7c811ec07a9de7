// psa-eval: per-point semantic predictions of a fine-tuned model (psa-finetune's model.pt), mIoU and per-class
// IoU, the confusion matrix as text and JSON, and SemanticKITTI .label prediction files (docs/finetune.md); with
// --task detection, KITTI AP (R40 and R11) of label_2 prediction files against GT label_2 files (docs/detection.md).
#include <ATen/Context.h>
#include <torch/nn/module.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/det/kitti_ap.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/seg/confusion_matrix.hpp"
#include "psa/trainer/seg/label_split.hpp"
#include "psa/trainer/seg/predict.hpp"
#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"

namespace fs = std::filesystem;
namespace seg = psa::trainer::seg;

namespace {

// OUT/sequences/XX/predictions/NNNNNN.label for "XX/NNNNNN" (the layout evaluate_semantics.py reads), else
// OUT/predictions/<id>.label.
fs::path prediction_path(const fs::path& out, const std::string& frame_id) {
  const std::string seq = seg::sequence_of(frame_id);
  if (seq.empty()) return out / "predictions" / (frame_id + ".label");
  return out / "sequences" / seq / "predictions" / (frame_id.substr(seq.size() + 1) + ".label");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Evaluate a fine-tuned segmentation model: mIoU, per-class IoU, confusion matrix, .label predictions.", "psa-eval"};
  psa::cli::CommonOptions common;
  std::string task = "segmentation", model_file, dataset, split = "val", out, device_name = "cpu", gt, pred, frames_file;
  std::vector<std::string> classes;
  std::vector<int> sequences;
  double voxel_size = 0;
  int threads = 0, max_frames = 0;
  bool no_labels_out = false;
  app.add_option("--task", task, "segmentation (a model on a dataset) or detection (label_2 predictions against GT)")
      ->check(CLI::IsMember({"segmentation", "detection"}));
  app.add_option("--model", model_file, "Segmentation model written by psa-finetune (RUN_DIR/model.pt)");
  app.add_option("--dataset", dataset, "Labelled dataset (docs/datasets.md)");
  app.add_option("--gt", gt, "Detection: GT label_2 folder (or the KITTI split folder holding label_2/)");
  app.add_option("--pred", pred, "Detection: prediction label_2 folder (16 fields: with scores)");
  app.add_option("--frames", frames_file, "Detection: ImageSets file of the frames to score (default: every GT file)");
  app.add_option("--classes", classes, "Detection: classes to score (default Car Pedestrian Cyclist)")->delimiter(',');
  app.add_option("--split", split, "val (SemanticKITTI sequence 08), train (00-07, 09, 10) or all")
      ->check(CLI::IsMember({"val", "train", "all"}));
  app.add_option("--sequences", sequences, "Evaluate exactly these sequence numbers (overrides --split)");
  app.add_option("--out", out, "Output folder: metrics.json, confusion.txt (ap.txt), sequences/XX/predictions/*.label")->required();
  app.add_option("--voxel-size", voxel_size, "Voxel edge in metres (0 = 0.1, the fine-tuning default)");
  app.add_option("--max-frames", max_frames, "Evaluate at most this many frames (0 = all)");
  app.add_flag("--no-label-files", no_labels_out, "Skip writing the .label prediction files");
  app.add_option("--device", device_name, "cpu, cuda or cuda:N");
  app.add_option("--threads", threads, "Compute threads (0 = every CPU available)");
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);

  return psa::cli::run(app, argc, argv, common, [&] {
    if (task == "detection") {
      if (gt.empty() || pred.empty()) throw psa::UsageError("--task detection needs --gt (label_2 folder) and --pred (prediction label_2 folder)");
      psa::trainer::det::KittiEvalParams params;
      if (!classes.empty()) params.classes = classes;
      std::fputs(psa::trainer::det::evaluate_kitti_folders(gt, pred, frames_file, params, out).c_str(), stdout);
      return 0;
    }
    if (model_file.empty() || dataset.empty()) throw psa::UsageError("--model and --dataset are required (or --task detection)");
    psa::trainer::keep_freed_memory_for_reuse();
    if (voxel_size < 0) throw psa::UsageError("--voxel-size must be >= 0, got " + std::to_string(voxel_size));
    if (max_frames < 0) throw psa::UsageError("--max-frames must be >= 0, got " + std::to_string(max_frames));
    const c10::Device device = psa::trainer::train::resolve_device(device_name);
    psa::trainer::set_compute_threads(threads);

    seg::SegModel model = seg::load_seg_model(model_file);
    model->to(device);
    model->eval();
    const psa::data::LearningMap& map = psa::data::learning_map(model->config().dataset);
    const std::vector<std::uint32_t> inverse = seg::inverse_learning_map(map);

    const std::vector<psa::data::FrameRef> all_frames = psa::data::discover_frames(dataset);
    std::vector<int> wanted = sequences;
    if (wanted.empty() && split == "val") wanted = {8};
    if (wanted.empty() && split == "train") wanted = {0, 1, 2, 3, 4, 5, 6, 7, 9, 10};
    std::vector<psa::data::FrameRef> frames = seg::filter_sequences(all_frames, wanted);
    if (frames.empty())
      throw psa::UsageError("no frame of " + dataset + " is in the '" + split + "' split (" + std::to_string(all_frames.size()) +
                            " frames found); try --split all or --sequences");
    if (max_frames > 0 && frames.size() > static_cast<std::size_t>(max_frames)) frames.resize(static_cast<std::size_t>(max_frames));

    seg::SegDataParams data;
    if (voxel_size > 0) data.voxel.voxel_size = voxel_size;
    seg::ConfusionMatrix confusion(map.num_classes(), map.ignore_id());
    psa::Progress progress("eval", frames.size(), psa::progress_mode_for(common.quiet));
    const auto start = std::chrono::steady_clock::now();
    std::size_t points = 0;
    for (const psa::data::FrameRef& ref : frames) {
      const psa::data::Frame frame = psa::data::read_frame(ref);
      seg::SegSample sample;
      try {
        sample = seg::make_eval_sample(frame, map, data);
      } catch (const psa::Error& e) {
        throw e.with_context({ref.points.string(), ref.id});
      }
      const std::vector<std::uint16_t> predicted = seg::predict_points(*model, sample, device, map.ignore_id());
      confusion.add(sample.point_label, predicted);
      points += predicted.size();
      if (!no_labels_out) psa::write_file_atomic(prediction_path(out, ref.id), seg::prediction_label_bytes(predicted, inverse));
      progress.advance();
    }
    progress.finish();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    nlohmann::json metrics = nlohmann::json::parse(confusion.to_json(map.class_names()));
    metrics["model"] = fs::absolute(model_file).lexically_normal().string();
    metrics["dataset"] = fs::absolute(dataset).lexically_normal().string();
    metrics["learning_map"] = map.dataset();
    metrics["split"] = sequences.empty() ? split : "sequences";
    metrics["frames"] = frames.size();
    metrics["frames_points"] = points;
    metrics["seconds"] = seconds;
    psa::write_file_atomic(fs::path(out) / "metrics.json", metrics.dump(1) + "\n");
    const std::string text = confusion.to_text(map.class_names());
    psa::write_file_atomic(fs::path(out) / "confusion.txt", text);
    std::fputs(text.c_str(), stdout);
    std::printf("frames %zu  points %zu  %.1f s\n", frames.size(), points, seconds);
    return 0;
  });
}
