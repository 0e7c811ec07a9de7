// Per-step time of fine-tuning at several thread counts, in one run: the real loop (run_finetune) on the same
// frames, seeds and backbone for each count, timed from its log.jsonl after the warm-up steps.
//   bench_finetune_step --dataset D [--backbone minkunet14] [--batch 4] [--points 20000] [--threads 1,2] [--steps 5]
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/seg/finetune.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace fs = std::filesystem;
using namespace psa::trainer;

namespace {

struct Timing {
  double step_ms = 0, load_ms = 0, voxels = 0;
};

Timing measure(const seg::FinetuneInputs& inputs, const MinkUNetConfig& backbone, int threads, int warmup, int steps, const fs::path& dir) {
  set_compute_threads(threads);
  fs::remove_all(dir);
  seg::FinetuneInputs run_inputs = inputs;
  run_inputs.train.max_steps = warmup + steps;
  {
    train::RunDirectory run(dir, {false, true});
    seg::SegModelConfig config;
    config.backbone = backbone;
    config.num_classes = inputs.map->num_classes();
    at::manual_seed(0);
    seg::SegModel model(config);
    (void)seg::run_finetune(*model, run, run_inputs, c10::Device(c10::kCPU), false);
  }
  Timing t;
  int n = 0;
  for (const auto& r : train::JsonlLog::read(dir / "log.jsonl")) {
    if (r.at("step").get<int>() <= warmup) continue;
    t.step_ms += r.at("step_ms").get<double>();
    t.load_ms += r.at("load_ms").get<double>();
    t.voxels += r.at("voxels").get<double>();
    ++n;
  }
  if (n == 0) throw psa::Error("no measured steps in the log", {(dir / "log.jsonl").string(), ""});
  t.step_ms /= n;
  t.load_ms /= n;
  t.voxels /= n;
  fs::remove_all(dir);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  keep_freed_memory_for_reuse();
  CLI::App app{"Per-step fine-tuning time at several thread counts, same run", "bench_finetune_step"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, false, false);
  std::string dataset, backbone = "minkunet14", scratch = (fs::temp_directory_path() / "psa-bench-finetune").string();
  int batch = 4, steps = 5, warmup = 2;
  std::int64_t points = 20000;
  std::vector<int> threads = {1, 2};
  app.add_option("--dataset", dataset, "Labelled dataset (SemanticKITTI layout)")->required();
  app.add_option("--backbone", backbone, "reference | minkunet14 | cpu | tiny");
  app.add_option("--batch", batch, "Frames per step");
  app.add_option("--points", points, "Points sampled per frame (data.max_points)");
  app.add_option("--threads", threads, "Thread counts, first is the baseline")->delimiter(',');
  app.add_option("--steps", steps, "Measured steps per thread count");
  app.add_option("--warmup", warmup, "Unmeasured steps first");
  app.add_option("--scratch", scratch, "Scratch folder for the runs");
  return psa::cli::run(app, argc, argv, common, [&]() -> int {
    const MinkUNetConfig config = minkunet_variant(backbone);
    seg::FinetuneInputs inputs;
    inputs.frames = psa::data::discover_frames(dataset);
    if (inputs.frames.empty()) throw psa::UsageError("no frames in " + dataset);
    inputs.map = &psa::data::learning_map("semantickitti");
    inputs.data.max_points = points;
    inputs.loss.ignore_index = inputs.map->ignore_id();
    inputs.train.batch_size = batch;
    inputs.train.checkpoint_every = 1000000;  // no checkpoint inside the measured steps
    inputs.quiet = true;
    std::printf("fine-tuning steps: %s backbone, batch %d, %lld points per frame, %zu frames, %d warm-up + %d measured steps\n", backbone.c_str(),
                batch, static_cast<long long>(points), inputs.frames.size(), warmup, steps);
    std::printf("%8s %10s %10s %10s %10s\n", "threads", "step_ms", "load_ms", "voxels", "speed-up");
    double base = 0;
    for (int t : threads) {
      const Timing timing = measure(inputs, config, t, warmup, steps, fs::path(scratch) / ("t" + std::to_string(t)));
      if (base == 0) base = timing.step_ms;
      std::printf("%8d %10.1f %10.1f %10.0f %9.2fx\n", t, timing.step_ms, timing.load_ms, timing.voxels, base / timing.step_ms);
    }
    return 0;
  });
}
