// Per-step time of pretraining, SC vs PSA-SC at the same batch (paper: PSA-SC 2.75 s/iter vs SC 4.1 s, -33%,
// because a beam-pattern view is sparser). Each method runs the real training loop (run_pretraining)
// for warm-up + measured steps in a scratch run folder; the breakdown comes from its log.jsonl.
//   bench_pretrain_step --dataset D --clusters C --boxes B [--config FILE] [--set k=v] [--steps N] [--warmup W]
#include <torch/csrc/autograd/profiler_legacy.h>

#include <algorithm>
#include <memory>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "psa/trainer/train/pretrain_config.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace fs = std::filesystem;
using namespace psa::trainer;

namespace {

struct Timing {
  double data = 0, load = 0, forward = 0, backward = 0, step = 0, voxels = 0;
  double total() const { return data + forward + backward + step; }
};

// Means over the log lines after the warm-up steps.
Timing measure(const psa::config::Tree& base, const std::string& method, const PretrainDataPaths& paths, int warmup, int steps,
               const fs::path& scratch, const std::string& trace_dir) {
  psa::config::Tree tree = base;
  tree.set("method", method, "bench");
  tree.set("optim.max_steps", std::to_string(warmup + steps), "bench");
  tree.set("run.checkpoint_every", "0", "bench");
  const auto config = train::resolve_pretrain_config(tree);
  const fs::path dir = scratch / method;
  fs::remove_all(dir);
  {
    train::RunDirectory run(dir, {false, true});
    train::PretrainRunOptions options;
    options.quiet = true;
    // torch's operator profiler over the whole run, as a Chrome trace (chrome://tracing, or aggregate per op).
    std::unique_ptr<torch::autograd::profiler::RecordProfile> trace;
    if (!trace_dir.empty()) {
      fs::create_directories(trace_dir);
      trace = std::make_unique<torch::autograd::profiler::RecordProfile>((fs::path(trace_dir) / (method + ".trace.json")).string());
    }
    train::run_pretraining(config, paths, run, local_collectives(), options);
  }
  const auto records = train::JsonlLog::read(dir / "log.jsonl");
  Timing t;
  int n = 0;
  for (const auto& r : records) {
    if (r.at("step").get<int>() <= warmup) continue;
    t.data += r.at("ms_data").get<double>();
    t.load += r.at("ms_load").get<double>();
    t.forward += r.at("ms_forward").get<double>();
    t.backward += r.at("ms_backward").get<double>();
    t.step += r.at("ms_step").get<double>();
    t.voxels += r.at("voxels_query").get<double>() + r.at("voxels_key").get<double>();
    ++n;
  }
  if (n == 0) throw psa::Error("no measured steps in the log", {(dir / "log.jsonl").string(), ""});
  for (double* v : {&t.data, &t.load, &t.forward, &t.backward, &t.step, &t.voxels}) *v /= n;
  fs::remove_all(dir);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  keep_freed_memory_for_reuse();
  CLI::App app{"Per-step pretraining time, SC vs PSA-SC at the same batch", "bench_pretrain_step"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, true, false);
  std::string dataset, clusters, boxes, scratch = (fs::temp_directory_path() / "psa-bench-pretrain").string();
  int steps = 5, warmup = 1;
  std::vector<std::string> methods = {"sc", "psa-sc"};
  std::string trace_dir;
  int rounds = 1;
  app.add_option("--dataset", dataset, "Dataset folder")->required();
  app.add_option("--clusters", clusters, "Cluster caches")->required();
  app.add_option("--boxes", boxes, "Box caches")->required();
  app.add_option("--steps", steps, "Measured steps per method");
  app.add_option("--warmup", warmup, "Unmeasured steps first");
  app.add_option("--scratch", scratch, "Scratch folder for the runs");
  app.add_option("--rounds", rounds, "Fresh runs per method, alternating methods; means over all of them")->check(CLI::PositiveNumber);
  app.add_option("--methods", methods, "Methods to time; the ratio needs sc and psa-sc")->delimiter(',');
  app.add_option("--trace", trace_dir, "Write a Chrome trace of torch's operators per method here (slows the run)");
  return psa::cli::run(app, argc, argv, common, [&]() -> int {
    const psa::config::Tree base = common.config_tree();
    const PretrainDataPaths paths{dataset, clusters, boxes};
    // Rounds alternate the methods, so a slow spell of a shared machine hits both; each round is a fresh run.
    std::map<std::string, std::vector<Timing>> results;
    std::vector<double> ratios;
    for (int round = 0; round < rounds; ++round) {
      for (const std::string& method : methods) results[method].push_back(measure(base, method, paths, warmup, steps, scratch, trace_dir));
      if (results.count("sc") && results.count("psa-sc")) {
        ratios.push_back(results["psa-sc"].back().total() / results["sc"].back().total());
        if (rounds > 1) std::printf("round %d: sc %.1f ms, psa-sc %.1f ms, ratio %.3f\n", round + 1, results["sc"].back().total(), results["psa-sc"].back().total(), ratios.back());
      }
    }
    std::printf("%-8s %10s %10s %10s %10s %10s %10s %12s\n", "method", "data_ms", "(load_ms)", "fwd_ms", "bwd_ms", "step_ms", "total_ms",
                "voxels/step");
    std::map<std::string, Timing> mean;
    for (const std::string& method : methods) {
      Timing& t = mean[method];
      for (const Timing& r : results[method])
        for (auto [sum, value] : {std::pair{&t.data, r.data}, {&t.load, r.load}, {&t.forward, r.forward}, {&t.backward, r.backward}, {&t.step, r.step},
                                  {&t.voxels, r.voxels}})
          *sum += value / rounds;
      std::printf("%-8s %10.1f %10.1f %10.1f %10.1f %10.1f %10.1f %12.0f\n", method.c_str(), t.data, t.load, t.forward, t.backward, t.step,
                  t.total(), t.voxels);
    }
    if (ratios.empty()) return 0;
    std::sort(ratios.begin(), ratios.end());
    const double ratio = mean["psa-sc"].total() / mean["sc"].total();
    std::printf("psa-sc / sc per-step time: %.3f (%+.1f%%; median of %zu rounds %.3f; paper: 2.75 / 4.1 = 0.671, -33%%)\n", ratio, (ratio - 1) * 100,
                ratios.size(), ratios[ratios.size() / 2]);
    return 0;
  });
}
