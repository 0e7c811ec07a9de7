// Pooling against a naive loop (values and gradients, both compute paths) and the feature-wise operators.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <vector>
#include <limits>

#include "psa/common/error.hpp"
#include "psa/trainer/hashed_dropout.hpp"
#include "psa/trainer/pooling.hpp"
#include "psa/trainer/row_linear.hpp"
#include "psa/trainer/sparse_features.hpp"
#include "trainer_test_util.hpp"

namespace psa::trainer {
namespace {

const auto kDouble = at::TensorOptions().dtype(at::kDouble);

// Naive segment max and the gradient it implies for upstream gradient `r`.
struct NaivePool {
  at::Tensor out, grad;
};
NaivePool naive_pool(const at::Tensor& x, const std::vector<std::int64_t>& ids, std::int64_t segments, const at::Tensor& r) {
  const std::int64_t rows = x.size(0), channels = x.size(1);
  NaivePool p{at::zeros({segments, channels}, kDouble), at::zeros({rows, channels}, kDouble)};
  auto xa = x.accessor<double, 2>();
  auto oa = p.out.accessor<double, 2>();
  auto ga = p.grad.accessor<double, 2>();
  auto ra = r.accessor<double, 2>();
  for (std::int64_t s = 0; s < segments; ++s)
    for (std::int64_t c = 0; c < channels; ++c) {
      std::int64_t best = -1;
      for (std::int64_t i = 0; i < rows; ++i)
        if (ids[static_cast<std::size_t>(i)] == s && (best < 0 || xa[i][c] > xa[best][c])) best = i;
      if (best < 0) continue;
      oa[s][c] = xa[best][c];
      ga[best][c] = ra[s][c];
    }
  return p;
}

TEST(SegmentMaxPool, MatchesANaiveLoopWithSkippedAndEmptySegments) {
  at::manual_seed(3);
  const std::int64_t rows = 300, channels = 37, segments = 12;
  std::mt19937 rng(4);
  std::vector<std::int64_t> ids(rows);
  for (auto& id : ids) {
    id = static_cast<std::int64_t>(rng() % 12) - 1;  // -1 = skipped
    if (id == 7) id = 8;                              // segment 7 stays empty
  }
  const at::Tensor id_tensor = at::from_blob(ids.data(), {rows}, at::kLong).clone();
  const at::Tensor r = at::randn({segments, channels}, kDouble);
  for (ComputeBackend backend : {ComputeBackend::cpu_kernels, ComputeBackend::tensor_ops}) {
    const at::Tensor x = at::randn({rows, channels}, kDouble).requires_grad_();
    const at::Tensor out = segment_max_pool(x, id_tensor, segments, backend);
    (out * r).sum().backward();
    const NaivePool expected = naive_pool(x.detach(), ids, segments, r);
    EXPECT_TRUE(out.equal(expected.out));
    EXPECT_TRUE(x.grad().equal(expected.grad));
    EXPECT_EQ(out[7].abs().sum().item<double>(), 0.0);
  }
}

TEST(SegmentMaxPool, GlobalPoolPerScene) {
  const at::Tensor coords = test_util::random_coordinates(3, 5, 0.4, {-3, 9, 0}, 8);
  const at::Tensor x = at::randn({coords.size(0), 6}, kDouble);
  const SparseTensor t(coords, x);
  const at::Tensor pooled = global_max_pool(t);
  ASSERT_EQ(pooled.size(0), 3);
  for (std::int64_t b = 0; b < 3; ++b) {
    const at::Tensor rows = at::nonzero(coords.select(1, 0).eq(b)).squeeze(1);
    EXPECT_TRUE(pooled[b].equal(std::get<0>(x.index_select(0, rows).max(0))));
  }
}

TEST(SegmentMaxPool, EmptyOneRowAndBadInput) {
  const at::Tensor none = segment_max_pool(at::zeros({0, 4}, kDouble), at::zeros({0}, at::kLong), 2);
  EXPECT_TRUE(none.equal(at::zeros({2, 4}, kDouble)));
  const at::Tensor one = at::tensor({-2.0, 5.0}, kDouble).view({1, 2});
  EXPECT_TRUE(segment_max_pool(one, at::tensor({0}, at::kLong), 1).equal(one));
  try {
    (void)segment_max_pool(at::randn({5, 2}), at::zeros({4}, at::kLong), 1);
    FAIL() << "expected a size error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("4 entries"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("5 rows"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)segment_max_pool(at::randn({2, 2}), at::tensor({0, 3}, at::kLong), 3), Error);
  EXPECT_THROW((void)segment_max_pool(at::randn({2}), at::tensor({0, 0}, at::kLong), 1), Error);
}

TEST(FeatureOps, BatchNormMatchesTheFormulaAndTracksRunningStats) {
  const at::Tensor coords = test_util::random_coordinates(1, 6, 0.5, {0, 0, 0}, 9);
  const at::Tensor x = at::randn({coords.size(0), 3}, kDouble) * 4 + 1;
  const SparseTensor t(coords, x);
  BatchNormState s{at::full({3}, 2.0, kDouble), at::full({3}, 0.5, kDouble), at::zeros({3}, kDouble), at::ones({3}, kDouble), true, 0.1, 1e-5};
  const at::Tensor y = batch_norm(t, s).features();
  const at::Tensor mean = x.mean(0), var = x.var(0, /*unbiased=*/false);
  EXPECT_LE(test_util::max_abs_diff(y, (x - mean) / at::sqrt(var + 1e-5) * 2 + 0.5), 1e-9);
  EXPECT_LE(test_util::max_abs_diff(s.running_mean, mean * 0.1), 1e-12);
  s.training = false;
  const at::Tensor z = batch_norm(t, s).features();
  EXPECT_LE(test_util::max_abs_diff(z, (x - s.running_mean) / at::sqrt(s.running_var + 1e-5) * 2 + 0.5), 1e-9);
  const SparseTensor empty(at::zeros({0, 4}, at::kInt), at::zeros({0, 3}, kDouble));
  EXPECT_EQ(batch_norm(empty, s).rows(), 0);
  s.weight = at::ones({4}, kDouble);
  EXPECT_THROW(batch_norm(t, s), Error);
}

TEST(FeatureOps, BatchNormOfOneRowKeepsTheRunningStatisticsFinite) {
  const SparseTensor one(at::tensor({0, 1, 2, 3}, at::kInt).reshape({1, 4}), at::tensor({3.0, -1.0}, kDouble).reshape({1, 2}));
  BatchNormState s{at::full({2}, 2.0, kDouble), at::full({2}, 0.5, kDouble), at::full({2}, 0.25, kDouble), at::full({2}, 4.0, kDouble), true, 0.1, 1e-5};
  const at::Tensor y = batch_norm(one, s).features();
  EXPECT_LE(test_util::max_abs_diff(y, at::full({1, 2}, 0.5, kDouble)), 1e-12);  // (x - mean) = 0, so beta
  EXPECT_TRUE(at::equal(s.running_mean, at::full({2}, 0.25, kDouble)));
  EXPECT_TRUE(at::equal(s.running_var, at::full({2}, 4.0, kDouble)));
}

TEST(FeatureOps, ReluDropoutCatAndAdd) {
  const at::Tensor coords = test_util::random_coordinates(2, 5, 0.5, {4, 4, 4}, 10);
  const SparseTensor a(coords, at::randn({coords.size(0), 3}, kDouble));
  EXPECT_TRUE(relu(a).features().equal(a.features().clamp_min(0)));
  EXPECT_TRUE(dropout(a, 0.4, false).features().equal(a.features()));
  EXPECT_TRUE(dropout(a, 1.0, true).features().equal(at::zeros_like(a.features())));
  const at::Tensor kept = dropout(a, 0.5, true).features();
  const at::Tensor nonzero = kept.ne(0);
  EXPECT_LE(test_util::max_abs_diff(kept.masked_select(nonzero), (a.features() * 2).masked_select(nonzero)), 1e-12);
  EXPECT_THROW(dropout(a, 1.5, true), UsageError);

  const SparseTensor b = a.with_features(at::randn({a.rows(), 2}, kDouble));
  const SparseTensor c = cat_features({a, b});
  EXPECT_EQ(c.channels(), 5);
  EXPECT_TRUE(c.features().narrow(1, 3, 2).equal(b.features()));
  const SparseTensor other(coords, at::randn({coords.size(0), 2}, kDouble));  // same voxels, another manager
  EXPECT_THROW(cat_features({a, other}), Error);
  const SparseTensor coarse(a.manager(), 2, at::randn({a.manager()->rows(2), 3}, kDouble));
  EXPECT_THROW(cat_features({a, coarse}), Error);
  EXPECT_TRUE(add_features(a, a).features().equal(a.features() * 2));
  EXPECT_THROW(add_features(a, b), Error);
}

}  // namespace
}  // namespace psa::trainer

namespace psa::trainer {
namespace {

TEST(HashedDropout, KeepsTheRightShareScalesAndBackpropagatesTheSameMask) {
  at::manual_seed(3);
  const at::Tensor x = (at::rand({20000, 24}) + 0.5).requires_grad_();  // no zeros, so a zero output means dropped
  const at::Tensor y = hashed_dropout(x, 0.4, true);
  const at::Tensor kept = y.detach().ne(0);
  const double share = kept.to(at::kDouble).mean().item<double>();
  EXPECT_NEAR(share, 0.6, 0.005);  // 480 000 draws: the standard deviation is 0.0007
  EXPECT_LE((y.detach().masked_select(kept) - x.detach().masked_select(kept) / 0.6).abs().max().item<double>(), 1e-5);
  // Columns and rows are equally affected (no stride pattern in the hash).
  const at::Tensor per_column = kept.to(at::kDouble).mean(0);
  EXPECT_LT((per_column - 0.6).abs().max().item<double>(), 0.02);
  y.sum().backward();
  EXPECT_TRUE(x.grad().ne(0).equal(kept));  // the backward recomputes the very same mask
  EXPECT_LE((x.grad().masked_select(kept) - 1.0 / 0.6).abs().max().item<double>(), 1e-5);
}

TEST(HashedDropout, SeededByTorchAndIndependentOfThreads) {
  const at::Tensor x = at::rand({5000, 16}) + 0.5;
  const int threads = at::get_num_threads();
  at::manual_seed(9);
  at::set_num_threads(1);
  const at::Tensor one = hashed_dropout(x, 0.3, true);
  at::manual_seed(9);
  at::set_num_threads(2);
  const at::Tensor two = hashed_dropout(x, 0.3, true);
  at::set_num_threads(threads);
  EXPECT_TRUE(one.equal(two));
  EXPECT_FALSE(hashed_dropout(x, 0.3, true).equal(two));  // the next draw is another mask
}

TEST(HashedDropout, EdgeCases) {
  const at::Tensor x = at::randn({7, 3});
  EXPECT_TRUE(hashed_dropout(x, 0.5, false).equal(x));
  EXPECT_TRUE(hashed_dropout(x, 0.0, true).equal(x));
  EXPECT_TRUE(hashed_dropout(x, 1.0, true).equal(at::zeros_like(x)));
  EXPECT_EQ(hashed_dropout(at::zeros({0, 3}), 0.5, true).size(0), 0);
  EXPECT_THROW(hashed_dropout(x, -0.1, true), UsageError);
  EXPECT_THROW(hashed_dropout(x, std::nan(""), true), UsageError);
}

}  // namespace
}  // namespace psa::trainer

namespace psa::trainer {
namespace {

// row_linear against at::linear: values and all three gradients, with and without bias, at tile-edge sizes.
void expect_like_linear(std::int64_t rows, std::int64_t in, std::int64_t out, bool with_bias, at::ScalarType dtype, double tolerance) {
  const auto options = at::TensorOptions().dtype(dtype);
  const at::Tensor x0 = at::randn({rows, in}, options), w0 = at::randn({out, in}, options), b0 = at::randn({out}, options);
  const at::Tensor g = at::randn({rows, out}, options);
  std::array<at::Tensor, 4> results[2];
  for (int ours = 0; ours < 2; ++ours) {
    const at::Tensor x = x0.clone().requires_grad_(), w = w0.clone().requires_grad_(), b = b0.clone().requires_grad_();
    const at::Tensor y = ours ? row_linear(x, w, with_bias ? b : at::Tensor()) : at::linear(x, w, with_bias ? b : at::Tensor());
    (y * g).sum().backward();
    results[ours] = {y.detach(), x.grad(), w.grad(), with_bias ? b.grad() : at::zeros({out}, options)};
  }
  for (int i = 0; i < 4; ++i) {
    const double scale = std::max(1.0, results[0][static_cast<std::size_t>(i)].abs().max().item<double>());
    EXPECT_LE(test_util::max_abs_diff(results[1][static_cast<std::size_t>(i)], results[0][static_cast<std::size_t>(i)]), tolerance * scale)
        << "output " << i << " rows " << rows << " in " << in << " out " << out << " bias " << with_bias;
  }
}

TEST(RowLinear, MatchesTorchLinear) {
  at::manual_seed(4);
  for (const auto& [rows, in, out] : std::vector<std::array<std::int64_t, 3>>{{1, 1, 1}, {5, 96, 256}, {3000, 96, 256}, {777, 256, 8}, {64, 17, 33}})
    for (bool bias : {false, true}) {
      expect_like_linear(rows, in, out, bias, at::kFloat, 2e-5);
      expect_like_linear(rows, in, out, bias, at::kDouble, 1e-12);
    }
}

TEST(RowLinear, NoRowsAndBadShapes) {
  const at::Tensor x = at::zeros({0, 4}).requires_grad_(), w = at::randn({3, 4}).requires_grad_();
  const at::Tensor y = row_linear(x, w, at::Tensor());
  EXPECT_EQ(y.size(0), 0);
  EXPECT_EQ(y.size(1), 3);
  y.sum().backward();
  EXPECT_EQ(w.grad().abs().sum().item<double>(), 0.0);
  EXPECT_THROW(row_linear(at::randn({2, 5}), w, at::Tensor()), Error);
  EXPECT_THROW(row_linear(at::randn({2, 4}), w, at::randn({4})), Error);
}

TEST(RowLinear, SameBitsForAnyThreadCount) {
  at::manual_seed(8);
  const at::Tensor x0 = at::randn({5000, 96}), w0 = at::randn({256, 96}), g = at::randn({5000, 256});
  std::array<at::Tensor, 3> first;
  const int threads = at::get_num_threads();
  for (int t : {1, 2, 3}) {
    at::set_num_threads(t);
    const at::Tensor x = x0.clone().requires_grad_(), w = w0.clone().requires_grad_();
    const at::Tensor y = row_linear(x, w, at::Tensor());
    (y * g).sum().backward();
    const std::array<at::Tensor, 3> now = {y.detach(), x.grad(), w.grad()};
    if (t == 1) first = now;
    for (int i = 0; i < 3; ++i) EXPECT_TRUE(now[static_cast<std::size_t>(i)].equal(first[static_cast<std::size_t>(i)])) << t << " threads, output " << i;
  }
  at::set_num_threads(threads);
}

}  // namespace
}  // namespace psa::trainer
