// The bar for the data-parallel runtime: 2 ranks x B scenes with synchronised batch norm and gradient
// all-reduce train a MinkUNet to the same weights (double precision, 1e-9) as 1 process with the 2B scenes, also
// when the 2-rank run is stopped, saved and resumed half-way.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/optim/sgd.h>
#include <torch/serialize/input-archive.h>
#include <torch/serialize/output-archive.h>

#include <cstdlib>
#include <optional>
#include <random>

#include "psa/trainer/distributed/gradient_all_reducer.hpp"
#include "psa/trainer/distributed/module_broadcast.hpp"
#include "psa/trainer/distributed/process_group_collectives.hpp"
#include "psa/trainer/distributed/sync_batch_norm.hpp"
#include "psa/trainer/minkunet.hpp"
#include "rank_processes.hpp"
#include "test_support.hpp"

namespace psa::trainer {
namespace {

constexpr int kScenesPerRank = 2;
constexpr int kRanks = 2;
constexpr int kSteps = 4;
// Double precision: the claim is equality of the math (measured: 7e-16 relative). In float, rounding differences
// of sums taken in another order (batch norm, GEMM blocks) grow through the steps: 2.2e-4 after 2 steps and
// 2.8e-3 after 4 (PSA_EQUIVALENCE_FLOAT=1 runs it in float with a 1e-2 bound).
const at::ScalarType kDtype = [] {
  const char* f = std::getenv("PSA_EQUIVALENCE_FLOAT");
  return f != nullptr && *f == '1' ? at::kFloat : at::kDouble;
}();

struct Scene {
  Voxelization voxels;
  at::Tensor target;  // [voxels, output channels] regression target
};

// Scene `index` of step `step`: random points in a 3 m box, voxelised; deterministic in (step, index), so every
// process builds the same scenes.
Scene make_scene(int step, int index, std::int64_t channels) {
  std::mt19937 rng(static_cast<std::uint32_t>(1000 * step + index + 1));
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  PointCloud c;
  for (int i = 0; i < 300; ++i) c.push_back(u(rng), u(rng), 0.5f * u(rng), u(rng));
  Scene s;
  s.voxels = voxelize(c, VoxelizeParams{});
  at::manual_seed(static_cast<std::uint64_t>(77 + 1000 * step + index));
  s.target = at::randn({s.voxels.voxels(), channels}, kDtype);
  return s;
}

// Mean squared error over the voxels of every rank: the local sum divided by the global voxel count, so the
// rank losses add up to the 1-process loss (the reducer then sums, GradientReduction::sum).
at::Tensor step_loss(MinkUNet& net, int step, int first_scene, int scenes, const Collectives& collectives) {
  std::vector<Scene> batch;
  for (int i = 0; i < scenes; ++i) batch.push_back(make_scene(step, first_scene + i, net->output_channels()));
  std::vector<const Voxelization*> frames;
  std::vector<at::Tensor> targets;
  for (const Scene& s : batch) {
    frames.push_back(&s.voxels);
    targets.push_back(s.target);
  }
  const VoxelBatch input = make_voxel_batch(frames, at::TensorOptions().dtype(kDtype));
  const at::Tensor out = net->forward(input.tensor).features();
  const at::Tensor rows = collectives.all_reduce_sum(at::full({1}, static_cast<double>(out.size(0)), at::kDouble));
  return (out - at::cat(targets, 0)).pow(2).sum() / rows.item<double>();
}

at::Tensor model_state(MinkUNet& net) {
  std::vector<at::Tensor> parts;
  for (const auto& p : net->parameters()) parts.push_back(p.detach().reshape({-1}));
  for (const auto& b : net->buffers()) parts.push_back(b.detach().reshape({-1}));
  return at::cat(parts).to(at::kDouble);
}

struct TrainRun {
  int first_step = 0, last_step = kSteps;   // steps [first, last)
  std::optional<std::filesystem::path> resume_from, save_to;
};

// Trains on steps [first_step, last_step) with this process's share of each step's scenes; the seed differs
// per rank on purpose (broadcast_module_state must make the start identical).
at::Tensor train(const Collectives& collectives, const TrainRun& run) {
  const int world = collectives.world_size(), rank = collectives.rank();
  at::manual_seed(rank == 0 ? 5 : 500 + rank);
  MinkUNet net(MinkUNetConfig::tiny());
  net->to(kDtype);
  enable_sync_batch_norm(*net, &collectives);
  net->train();
  broadcast_module_state(*net, collectives);
  torch::optim::SGD optimizer(net->parameters(), torch::optim::SGDOptions(0.05).momentum(0.9));
  if (run.resume_from) {
    torch::serialize::InputArchive archive;
    archive.load_from(run.resume_from->string());
    net->load(archive);
    optimizer.load(archive);
  }
  GradientAllReducerParams rp;
  rp.reduction = GradientReduction::sum;
  rp.bucket_megabytes = 0.002;  // a few kB: several buckets even for the tiny model
  GradientAllReducer reducer(net->parameters(), collectives, rp);
  const int scenes = kScenesPerRank * kRanks / world;
  for (int step = run.first_step; step < run.last_step; ++step) {
    optimizer.zero_grad();
    reducer.prepare_for_backward();
    step_loss(net, step, rank * scenes, scenes, collectives).backward();
    reducer.synchronize();
    optimizer.step();
  }
  if (run.save_to && rank == 0) {
    torch::serialize::OutputArchive archive;
    net->save(archive);
    optimizer.save(archive);
    archive.save_to(run.save_to->string());
  }
  return model_state(net);
}

double relative_difference(const at::Tensor& a, const at::Tensor& b) {
  return (a - b).abs().max().item<double>() / (1e-3 + b.abs().max().item<double>());
}

TEST(DataParallel, TwoRanksWithSyncBatchNormMatchOneProcessWithTheWholeBatch) {
  test::TempDir dir;
  const auto half = dir / "half.pt";
  const std::string failures = test_dist::run_ranks(
      kRanks, dir.path(),
      [&](int rank) {
        ProcessGroupCollectives pg(test_dist::file_store_options(rank, kRanks, dir / "store"));
        // Uninterrupted, then stopped at step 2 + resumed from the saved state.
        test_dist::write_values(dir / ("full" + std::to_string(rank)), train(pg, {0, kSteps, {}, {}}));
        test_dist::write_values(dir / ("half" + std::to_string(rank)), train(pg, {0, kSteps / 2, {}, half}));
        pg.barrier();  // rank 0 has written the state
        test_dist::write_values(dir / ("resumed" + std::to_string(rank)), train(pg, {kSteps / 2, kSteps, half, {}}));
      },
      120);
  ASSERT_EQ(failures, "");
  const double tolerance = kDtype == at::kDouble ? 1e-9 : 1e-2;
  const at::Tensor start = [] {
    at::manual_seed(5);
    MinkUNet net(MinkUNetConfig::tiny());
    net->to(kDtype);
    return model_state(net);
  }();
  const at::Tensor full = train(local_collectives(), {0, kSteps, {}, {}});
  const at::Tensor halfway = train(local_collectives(), {0, kSteps / 2, {}, {}});
  // Training moved the weights well beyond the tolerance, so equality below is not trivial.
  ASSERT_GT(relative_difference(full, start), 1e-2);
  for (int r = 0; r < kRanks; ++r) {
    const std::string rs = std::to_string(r);
    EXPECT_LT(relative_difference(test_dist::read_values(dir / ("full" + rs)), full), tolerance) << "rank " << r << " uninterrupted";
    std::printf("rank %d: relative difference to 1 process %.3g after %d steps, %.3g resumed\n", r,
                relative_difference(test_dist::read_values(dir / ("full" + rs)), full), kSteps,
                relative_difference(test_dist::read_values(dir / ("resumed" + rs)), full));
    EXPECT_LT(relative_difference(test_dist::read_values(dir / ("half" + rs)), halfway), tolerance) << "rank " << r << " at the checkpoint";
    EXPECT_LT(relative_difference(test_dist::read_values(dir / ("resumed" + rs)), full), tolerance) << "rank " << r << " resumed";
  }
}

}  // namespace
}  // namespace psa::trainer
