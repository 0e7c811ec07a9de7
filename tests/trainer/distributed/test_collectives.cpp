// c10d collectives between 2 forked ranks: gather with unequal (and zero) row counts, sums, the
// differentiable sum's gradient, module broadcast, bucketed gradient averaging, and synchronised batch norm
// against torch's batch norm on the concatenated rows.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/nn/modules/linear.h>

#include <stdexcept>

#include "psa/common/error.hpp"
#include "psa/trainer/distributed/gradient_all_reducer.hpp"
#include "psa/trainer/distributed/module_broadcast.hpp"
#include "psa/trainer/distributed/process_group_collectives.hpp"
#include "psa/trainer/distributed/sync_batch_norm.hpp"
#include "rank_processes.hpp"
#include "test_support.hpp"

namespace psa::trainer {
namespace {

using test_dist::file_store_options;
using test_dist::run_ranks;

// Children cannot use gtest assertions: they throw, and run_ranks reports the message.
void require_close(const at::Tensor& got, const at::Tensor& want, const std::string& what, double tol = 1e-5) {
  if (got.sizes() != want.sizes())
    throw std::runtime_error(what + ": shape " + c10::str(got.sizes()) + ", expected " + c10::str(want.sizes()));
  if (got.numel() == 0) return;
  const double diff = (got.to(at::kDouble) - want.to(at::kDouble)).abs().max().item<double>();
  if (!(diff <= tol)) throw std::runtime_error(what + ": max difference " + std::to_string(diff) + "\n got " + c10::str(got) + "\n want " + c10::str(want));
}

TEST(ProcessGroupCollectives, GatherAndSumWithUnequalAndEmptyRows) {
  test::TempDir dir;
  const std::string failures = run_ranks(2, dir.path(), [&](int rank) {
    ProcessGroupCollectives pg(file_store_options(rank, 2, dir / "store"));
    if (pg.world_size() != 2 || pg.rank() != rank) throw std::runtime_error("wrong rank/world");
    // rank 0: 1 row, rank 1: 3 rows.
    const at::Tensor mine = at::arange(rank == 0 ? 1 : 3, at::kFloat).unsqueeze(1).mul(10).add(rank * 100).repeat({1, 3});
    const at::Tensor want = at::cat({at::arange(1, at::kFloat).unsqueeze(1).mul(10).repeat({1, 3}),
                                     at::arange(3, at::kFloat).unsqueeze(1).mul(10).add(100).repeat({1, 3})});
    require_close(pg.all_gather_rows(mine), want, "gather 1 + 3 rows");
    // Rank 0 contributes nothing; integer rows keep their dtype.
    const at::Tensor ids = rank == 0 ? at::empty({0, 2}, at::kLong) : at::tensor(std::vector<std::int64_t>{7, 8, 9, 10}).view({2, 2});
    const at::Tensor gathered = pg.all_gather_rows(ids);
    if (gathered.scalar_type() != at::kLong) throw std::runtime_error("gather changed the dtype");
    require_close(gathered, at::tensor(std::vector<std::int64_t>{7, 8, 9, 10}).view({2, 2}), "gather 0 + 2 rows");
    require_close(pg.all_gather_rows(at::empty({0, 5})), at::empty({0, 5}), "gather 0 + 0 rows");
    require_close(pg.all_reduce_sum(at::full({2, 2}, rank + 1.0)), at::full({2, 2}, 3.0), "sum");
    at::Tensor async = at::full({4}, rank + 1.0);
    PendingCollective pending = pg.all_reduce_sum_async(async);
    pending.wait();
    require_close(async, at::full({4}, 3.0), "async sum");
    at::Tensor b = at::full({3}, rank == 1 ? 5.0 : -1.0);
    pg.broadcast(b, 1);
    require_close(b, at::full({3}, 5.0), "broadcast from rank 1");
    // Mismatched trailing shapes: both ranks see the shapes and fail with the numbers, neither hangs.
    bool threw = false;
    try {
      pg.all_gather_rows(at::zeros({2, rank == 0 ? 3 : 4}));
    } catch (const Error& e) {
      threw = std::string(e.what()).find("values per row") != std::string::npos;
    }
    if (!threw) throw std::runtime_error("mismatched row widths were not reported");
    pg.barrier();
  });
  EXPECT_EQ(failures, "");
}

TEST(ProcessGroupCollectives, DifferentiableSumSumsGradientsOverRanks) {
  test::TempDir dir;
  const std::string failures = run_ranks(2, dir.path(), [&](int rank) {
    ProcessGroupCollectives pg(file_store_options(rank, 2, dir / "store"));
    const double r1 = rank + 1.0;
    at::Tensor x = at::tensor(std::vector<double>{r1, 2 * r1}).requires_grad_(true);
    const at::Tensor y = pg.all_reduce_sum_differentiable(x);
    require_close(y.detach(), at::tensor(std::vector<double>{3, 6}), "forward");
    // Total loss: sum_r (r+1) * sum(y), so d/dx_r = 1 + 2 on every rank.
    (y * r1).sum().backward();
    require_close(x.grad(), at::full({2}, 3.0, at::kDouble), "gradient");
  });
  EXPECT_EQ(failures, "");
}

TEST(ProcessGroupCollectives, OneRankGroupIsTheIdentity) {
  test::TempDir dir;
  const std::string failures = run_ranks(1, dir.path(), [&](int rank) {
    ProcessGroupCollectives pg(file_store_options(rank, 1, dir / "store"));
    const at::Tensor t = at::randn({3, 2});
    require_close(pg.all_gather_rows(t), t, "gather");
    require_close(pg.all_reduce_sum(t), t, "sum");
  });
  EXPECT_EQ(failures, "");
}

// Rank r's loss is (r+1) * sum(c_i * p_i), so its gradients are (r+1) * c_i: mean 1.5 c_i, sum 3 c_i.
void check_reducer(int rank, const std::filesystem::path& store, GradientAllReducerParams params) {
  ProcessGroupCollectives pg(file_store_options(rank, 2, store));
  std::vector<at::Tensor> p;
  for (std::int64_t n : {5, 300, 1, 40}) p.push_back(at::zeros({n}, at::kFloat).requires_grad_(true));
  at::Tensor frozen = at::zeros({3}, at::kFloat);  // no requires_grad: not reduced
  p.push_back(frozen);
  GradientAllReducer reducer(p, pg, params);
  const double scale = params.reduction == GradientReduction::mean ? 1.5 : 3.0;
  for (int step = 0; step < 3; ++step) {
    for (auto& t : p)
      if (t.grad().defined()) t.mutable_grad().zero_();
    reducer.prepare_for_backward();
    at::Tensor loss = at::zeros({}, at::kFloat);
    // p[3] is unused: it gets zeros, on every rank, without hanging the bucket it shares.
    for (int i = 0; i < 3; ++i) loss = loss + (p[static_cast<std::size_t>(i)] * at::arange(p[static_cast<std::size_t>(i)].numel(), at::kFloat).add(step + i)).sum();
    (loss * (rank + 1.0)).backward();
    reducer.synchronize();
    for (int i = 0; i < 3; ++i)
      require_close(p[static_cast<std::size_t>(i)].grad(), at::arange(p[static_cast<std::size_t>(i)].numel(), at::kFloat).add(step + i).mul(scale),
                    "parameter " + std::to_string(i) + " step " + std::to_string(step));
    require_close(p[3].grad(), at::zeros({40}), "unused parameter");
  }
  if (frozen.grad().defined()) throw std::runtime_error("a parameter without requires_grad got a gradient");
}

TEST(GradientAllReducer, AveragesOverRanksInSeveralBuckets) {
  for (const bool overlap : {true, false}) {
    test::TempDir dir;
    GradientAllReducerParams params;
    params.bucket_megabytes = 1000.0 / (1024 * 1024);  // 1000 bytes: the 300-float parameter gets a bucket of its own
    params.overlap_with_backward = overlap;
    EXPECT_EQ(run_ranks(2, dir.path(), [&](int rank) { check_reducer(rank, dir / "store", params); }), "") << "overlap " << overlap;
  }
  test::TempDir dir;
  GradientAllReducerParams sum;
  sum.reduction = GradientReduction::sum;
  EXPECT_EQ(run_ranks(2, dir.path(), [&](int rank) { check_reducer(rank, dir / "store", sum); }), "");
}

TEST(GradientAllReducer, BucketLayoutIsReverseRegistrationOrder) {
  test::TempDir dir;
  const std::string failures = run_ranks(2, dir.path(), [&](int rank) {
    ProcessGroupCollectives pg(file_store_options(rank, 2, dir / "store"));
    std::vector<at::Tensor> p;
    for (std::int64_t n : {100, 100, 100, 500}) p.push_back(at::zeros({n}).requires_grad_(true));
    GradientAllReducerParams params;
    params.bucket_megabytes = 1000.0 / (1024 * 1024);
    GradientAllReducer reducer(p, pg, params);
    const std::vector<std::vector<std::size_t>> want{{3}, {2, 1}, {0}};
    if (reducer.bucket_layout() != want) throw std::runtime_error("unexpected bucket layout, " + std::to_string(reducer.bucket_count()) + " buckets");
  });
  EXPECT_EQ(failures, "");
  // Ranks with different models are refused at construction instead of mixing gradients.
  test::TempDir dir2;
  const std::string mismatch = run_ranks(2, dir2.path(), [&](int rank) {
    ProcessGroupCollectives pg(file_store_options(rank, 2, dir2 / "store"));
    std::vector<at::Tensor> p{at::zeros({rank == 0 ? 10 : 11}).requires_grad_(true)};
    try {
      GradientAllReducer reducer(p, pg);
    } catch (const Error& e) {
      if (std::string(e.what()).find("ranks disagree") != std::string::npos) return;
    }
    throw std::runtime_error("mismatched models were accepted");
  });
  EXPECT_EQ(mismatch, "");
  EXPECT_THROW(GradientAllReducer({}, local_collectives(), GradientAllReducerParams{0, true, GradientReduction::mean}), UsageError);
}

TEST(ModuleBroadcast, EveryRankGetsRootsWeights) {
  test::TempDir dir;
  const std::string failures = run_ranks(2, dir.path(), [&](int rank) {
    ProcessGroupCollectives pg(file_store_options(rank, 2, dir / "store"));
    at::manual_seed(rank == 0 ? 7 : 99);
    torch::nn::Linear linear(4, 3);
    if (broadcast_module_state(*linear, pg) != 2) throw std::runtime_error("expected weight and bias");
    test_dist::write_values(dir / ("weights" + std::to_string(rank)), at::cat({linear->weight.reshape({-1}), linear->bias}));
  });
  ASSERT_EQ(failures, "");
  at::manual_seed(7);
  torch::nn::Linear reference(4, 3);
  const at::Tensor want = at::cat({reference->weight.reshape({-1}), reference->bias}).detach().to(at::kDouble);
  for (int r = 0; r < 2; ++r) EXPECT_TRUE(at::equal(test_dist::read_values(dir / ("weights" + std::to_string(r))), want)) << "rank " << r;
  torch::nn::Linear untouched(4, 3);
  EXPECT_EQ(broadcast_module_state(*untouched, local_collectives()), 0u);
}

// torch's batch norm on all rows, with the gradients of a fixed weighted loss.
struct BatchNormReference {
  at::Tensor out, grad_x, grad_weight, grad_bias, running_mean, running_var;
};
BatchNormReference reference_batch_norm(const at::Tensor& x_in, const at::Tensor& loss_weights) {
  BatchNormReference r;
  at::Tensor x = x_in.clone().requires_grad_(true);
  at::Tensor w = at::linspace(0.5, 1.5, x.size(1)).requires_grad_(true), b = at::linspace(-1, 1, x.size(1)).requires_grad_(true);
  r.running_mean = at::zeros({x.size(1)});
  r.running_var = at::ones({x.size(1)});
  r.out = at::batch_norm(x, w, b, r.running_mean, r.running_var, true, 0.1, 1e-5, false);
  (r.out * loss_weights).sum().backward();
  r.grad_x = x.grad();
  r.grad_weight = w.grad();
  r.grad_bias = b.grad();
  return r;
}

TEST(SyncBatchNorm, OneProcessMatchesTorch) {
  at::manual_seed(3);
  const at::Tensor x0 = at::randn({50, 4}).mul(3).add(2), lw = at::randn({50, 4});
  const BatchNormReference ref = reference_batch_norm(x0, lw);
  at::Tensor x = x0.clone().requires_grad_(true);
  at::Tensor w = at::linspace(0.5, 1.5, 4).requires_grad_(true), b = at::linspace(-1, 1, 4).requires_grad_(true);
  BatchNormState s{w, b, at::zeros({4}), at::ones({4}), true, 0.1, 1e-5};
  const at::Tensor out = sync_batch_norm(x, s, local_collectives());
  (out * lw).sum().backward();
  EXPECT_LT((out - ref.out).abs().max().item<double>(), 1e-5);
  EXPECT_LT((x.grad() - ref.grad_x).abs().max().item<double>(), 1e-5);
  EXPECT_LT((w.grad() - ref.grad_weight).abs().max().item<double>(), 1e-4);
  EXPECT_LT((b.grad() - ref.grad_bias).abs().max().item<double>(), 1e-4);
  EXPECT_LT((s.running_mean - ref.running_mean).abs().max().item<double>(), 1e-6);
  EXPECT_LT((s.running_var - ref.running_var).abs().max().item<double>(), 1e-5);
  // No rows anywhere: passes through, statistics untouched.
  BatchNormState e{w, b, at::zeros({4}), at::ones({4}), true, 0.1, 1e-5};
  EXPECT_EQ(sync_batch_norm(at::zeros({0, 4}), e, local_collectives()).size(0), 0);
  EXPECT_TRUE(at::equal(e.running_var, at::ones({4})));
  EXPECT_THROW(sync_batch_norm(at::zeros({4}), e, local_collectives()), Error);
}

TEST(SyncBatchNorm, TwoRanksMatchTorchOnAllRows) {
  at::manual_seed(4);
  const at::Tensor x0 = at::randn({30, 3}).mul(2).add(-1), lw = at::randn({30, 3});
  const BatchNormReference ref = reference_batch_norm(x0, lw);
  // Split 0 | 30 first (a rank without voxels must still take part), then 11 | 19.
  for (const std::int64_t split : {0, 11}) {
    test::TempDir dir;
    const std::string failures = run_ranks(2, dir.path(), [&](int rank) {
      ProcessGroupCollectives pg(file_store_options(rank, 2, dir / "store"));
      const std::int64_t begin = rank == 0 ? 0 : split, rows = rank == 0 ? split : 30 - split;
      at::Tensor x = x0.narrow(0, begin, rows).clone().requires_grad_(true);
      at::Tensor w = at::linspace(0.5, 1.5, 3).requires_grad_(true), b = at::linspace(-1, 1, 3).requires_grad_(true);
      BatchNormState s{w, b, at::zeros({3}), at::ones({3}), true, 0.1, 1e-5, &pg};
      const at::Tensor out = sync_batch_norm(x, s, pg);
      (out * lw.narrow(0, begin, rows)).sum().backward();
      require_close(out.detach(), ref.out.narrow(0, begin, rows), "output");
      require_close(x.grad(), ref.grad_x.narrow(0, begin, rows), "input gradient");
      // Parameter gradients are per-rank parts; their sum over ranks is torch's.
      require_close(pg.all_reduce_sum(w.grad()), ref.grad_weight, "weight gradient", 1e-4);
      require_close(pg.all_reduce_sum(b.grad()), ref.grad_bias, "bias gradient", 1e-4);
      require_close(s.running_mean, ref.running_mean, "running mean");
      require_close(s.running_var, ref.running_var, "running var");
    });
    EXPECT_EQ(failures, "") << "split " << split;
  }
}

}  // namespace
}  // namespace psa::trainer
