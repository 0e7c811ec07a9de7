// Data-parallel scaling on one machine: steps/s of MinkUNet training (synchronised BN, bucketed gradient
// all-reduce over Gloo, SGD) with 1, 2, ... ranks forked here, each with one compute thread and its own
// scenes (weak scaling: every rank keeps --scenes-per-rank scenes per step). Prints a table and optional JSON.
//   bench_data_parallel [--ranks 1,2] [--steps 8] [--warmup 2] [--scenes-per-rank 2] [--points 20000]
//                       [--model tiny|minkunet14|reference] [--bucket-mb 25] [--no-overlap] [--json FILE]
#include <sys/wait.h>
#include <unistd.h>

#include <ATen/ATen.h>
#include <torch/optim/sgd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/distributed/data_parallel.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/runtime.hpp"

namespace fs = std::filesystem;
using namespace psa::trainer;
using Clock = std::chrono::steady_clock;

namespace {

struct BenchOptions {
  std::vector<int> ranks = {1, 2};   // world sizes to measure
  int steps = 8;                     // measured steps per world size
  int warmup = 2;                    // steps before measuring (allocator, kernel maps)
  int scenes_per_rank = 2;           // scenes per rank per step (weak scaling)
  int points = 20000;                // points per synthetic scene (40 m x 40 m x 4 m box)
  std::string model = "minkunet14";  // tiny | minkunet14 | reference
  double bucket_mb = 25;             // gradient bucket size, MB
  bool no_overlap = false;           // reduce after backward instead of from gradient hooks
  std::string json;                  // write the results here
};

MinkUNetConfig model_config(const std::string& name) { return minkunet_variant(name); }

Voxelization scene(int seed, int points) {
  std::mt19937 rng(static_cast<std::uint32_t>(seed));
  std::uniform_real_distribution<float> xy(-20.f, 20.f), z(-2.f, 2.f), i(0.f, 1.f);
  psa::PointCloud c;
  for (int k = 0; k < points; ++k) c.push_back(xy(rng), xy(rng), z(rng), i(rng));
  return voxelize(c, VoxelizeParams{});
}

struct RankTiming {
  double step_ms = 0;     // mean wall time per measured step
  double reduce_ms = 0;   // mean time in after_backward (gradient all-reduce not hidden behind backward)
  double voxels = 0;      // mean voxels per step on this rank
};

RankTiming run_rank(int rank, int world, const fs::path& store, const BenchOptions& o) {
  set_compute_threads(1);
  keep_freed_memory_for_reuse();
  DistributedOptions d;
  d.world_size = world;
  d.rank = rank;
  d.rendezvous_file = store.string();
  d = resolve_distributed_options(d, [](const char*) { return std::optional<std::string>(); });
  DataParallelParams p;
  p.gradients.bucket_megabytes = o.bucket_mb;
  p.gradients.overlap_with_backward = !o.no_overlap;
  DataParallel dp(d, p);
  at::manual_seed(1);
  MinkUNet net(model_config(o.model));
  net->train();
  dp.model_ready(*net, net->parameters());
  torch::optim::SGD sgd(net->parameters(), torch::optim::SGDOptions(0.01).momentum(0.9));
  RankTiming t;
  for (int step = 0; step < o.warmup + o.steps; ++step) {
    std::vector<Voxelization> scenes;
    for (int s = 0; s < o.scenes_per_rank; ++s) scenes.push_back(scene(100000 * step + 1000 * rank + s, o.points));
    std::vector<const Voxelization*> frames;
    for (const auto& s : scenes) frames.push_back(&s);
    dp.barrier();  // every rank starts the step together, so the step time includes waiting for the slowest
    const auto t0 = Clock::now();
    const VoxelBatch batch = make_voxel_batch(frames, at::TensorOptions().dtype(at::kFloat));
    sgd.zero_grad();
    dp.before_backward();
    net->forward(batch.tensor).features().pow(2).mean().backward();
    const auto t1 = Clock::now();
    dp.after_backward();
    const auto t2 = Clock::now();
    sgd.step();
    const auto t3 = Clock::now();
    if (step >= o.warmup) {
      t.step_ms += std::chrono::duration<double, std::milli>(t3 - t0).count() / o.steps;
      t.reduce_ms += std::chrono::duration<double, std::milli>(t2 - t1).count() / o.steps;
      t.voxels += static_cast<double>(batch.tensor.rows()) / o.steps;
    }
  }
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Data-parallel training steps/s for 1..N local ranks (docs/distributed.md)", "bench_data_parallel"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, false, false);
  BenchOptions o;
  app.add_option("--ranks", o.ranks, "World sizes to measure")->delimiter(',');
  app.add_option("--steps", o.steps, "Measured steps")->check(CLI::PositiveNumber);
  app.add_option("--warmup", o.warmup, "Warm-up steps")->check(CLI::NonNegativeNumber);
  app.add_option("--scenes-per-rank", o.scenes_per_rank, "Scenes per rank per step")->check(CLI::PositiveNumber);
  app.add_option("--points", o.points, "Points per synthetic scene")->check(CLI::PositiveNumber);
  app.add_option("--model", o.model, "tiny, minkunet14 or reference");
  app.add_option("--bucket-mb", o.bucket_mb, "Gradient bucket size, MB");
  app.add_flag("--no-overlap", o.no_overlap, "All-reduce after backward instead of during it");
  app.add_option("--json", o.json, "Write the results as JSON to this file");
  return psa::cli::run(app, argc, argv, common, [&]() -> int {
    model_config(o.model);
    nlohmann::json results = nlohmann::json::array();
    double base_scenes_per_s = 0;
    std::printf("%-6s %-10s %-12s %-12s %-14s %-10s %s\n", "ranks", "steps/s", "scenes/s", "step ms", "all-reduce ms", "voxels", "efficiency");
    for (int world : o.ranks) {
      if (world < 1) throw psa::UsageError("--ranks entries must be >= 1, got " + std::to_string(world));
      const fs::path scratch = fs::temp_directory_path() / ("psa-bench-dp-" + std::to_string(getpid()) + "-" + std::to_string(world));
      fs::create_directories(scratch);
      std::vector<pid_t> pids;
      std::fflush(stdout);  // or every child flushes the parent's buffered lines again
      for (int r = 0; r < world; ++r) {
        const pid_t pid = fork();
        if (pid < 0) throw psa::Error("fork failed");
        if (pid == 0) {
          int code = 0;
          try {
            const RankTiming t = run_rank(r, world, scratch / "store", o);
            std::ofstream(scratch / ("rank" + std::to_string(r))) << t.step_ms << " " << t.reduce_ms << " " << t.voxels << "\n";
          } catch (const std::exception& e) {
            std::fprintf(stderr, "bench_data_parallel: rank %d: %s\n", r, e.what());
            code = 1;
          }
          std::fflush(nullptr);
          _exit(code);
        }
        pids.push_back(pid);
      }
      bool failed = false;
      for (pid_t pid : pids) {
        int status = 0;
        waitpid(pid, &status, 0);
        failed = failed || !WIFEXITED(status) || WEXITSTATUS(status) != 0;
      }
      if (failed) throw psa::Error("a rank failed for world size " + std::to_string(world));
      RankTiming worst;  // the slowest rank sets the pace
      for (int r = 0; r < world; ++r) {
        RankTiming t;
        std::ifstream(scratch / ("rank" + std::to_string(r))) >> t.step_ms >> t.reduce_ms >> t.voxels;
        if (t.step_ms > worst.step_ms) worst = t;
      }
      fs::remove_all(scratch);
      const double steps_per_s = 1000.0 / worst.step_ms, scenes_per_s = steps_per_s * world * o.scenes_per_rank;
      if (world == o.ranks.front()) base_scenes_per_s = scenes_per_s / world;
      const double efficiency = scenes_per_s / (world * base_scenes_per_s);
      std::printf("%-6d %-10.3f %-12.3f %-12.1f %-14.1f %-10.0f %.0f%%\n", world, steps_per_s, scenes_per_s, worst.step_ms, worst.reduce_ms, worst.voxels,
                  100 * efficiency);
      results.push_back({{"ranks", world}, {"steps_per_s", steps_per_s}, {"scenes_per_s", scenes_per_s}, {"step_ms", worst.step_ms},
                         {"allreduce_ms", worst.reduce_ms}, {"voxels_per_rank", worst.voxels}, {"efficiency", efficiency}});
    }
    if (!o.json.empty())
      psa::write_file_atomic(o.json, nlohmann::json{{"model", o.model}, {"scenes_per_rank", o.scenes_per_rank}, {"points", o.points},
                                                    {"bucket_mb", o.bucket_mb}, {"overlap", !o.no_overlap}, {"results", results}}
                                             .dump(2) + "\n");
    return 0;
  });
}
