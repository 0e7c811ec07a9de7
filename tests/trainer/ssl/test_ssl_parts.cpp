// The pieces of the pretraining model, each against hand-computed values or a torch reference: box target
// code, smooth L1, InfoNCE (and its similarity diagnostics), the embedding spread, the MoCo ring queue, the EMA update, synchronised batch norm vs BatchNorm1d, the
// heads and the configuration presets.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/serialize.h>

#include <cmath>
#include <sstream>
#include <vector>

#include "psa/common/error.hpp"
#include "psa/trainer/ssl/box_coder.hpp"
#include "psa/trainer/ssl/box_head.hpp"
#include "psa/trainer/ssl/delta_heads.hpp"
#include "psa/trainer/ssl/ema.hpp"
#include "psa/trainer/ssl/embedding_spread.hpp"
#include "psa/trainer/ssl/losses.hpp"
#include "psa/trainer/ssl/moco_queue.hpp"
#include "psa/trainer/ssl/pretrain_model_config.hpp"
#include "psa/trainer/ssl/projection_head.hpp"
#include "psa/trainer/ssl/synced_batch_norm.hpp"

namespace psa::trainer {
namespace {

const double kPi = std::acos(-1.0);

at::Tensor rows(std::vector<std::vector<float>> values) {
  const std::int64_t n = static_cast<std::int64_t>(values.size()), c = n ? static_cast<std::int64_t>(values[0].size()) : 0;
  at::Tensor t = at::zeros({n, c});
  for (std::int64_t i = 0; i < n; ++i)
    for (std::int64_t j = 0; j < c; ++j) t[i][j] = values[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
  return t;
}

double max_diff(const at::Tensor& a, const at::Tensor& b) { return a.numel() == 0 ? 0.0 : (a - b).abs().max().item<double>(); }

// ---------------------------------------------------------------------------------------------- box coder

TEST(BoxCoder, HandComputedCode) {
  const at::Tensor anchor = rows({{1.0f, 2.0f, -1.0f}});
  const at::Tensor box = rows({{2.0f, 3.0f, -0.5f, 4.0f, 2.0f, 1.5f, static_cast<float>(kPi / 2)}});
  const at::Tensor code = encode_box_targets(anchor, box);
  ASSERT_EQ(code.sizes(), (at::IntArrayRef{1, 8}));
  const float s = static_cast<float>(1.0 / std::sqrt(2.0));
  const at::Tensor expected = rows({{s, s, 0.5f, std::log(4.0f), std::log(2.0f), std::log(1.5f), 0.0f, 1.0f}});
  EXPECT_LT(max_diff(code, expected), 1e-6);
}

TEST(BoxCoder, NonUnitAnchorAndSizeClamp) {
  const BoxCoderParams params{3.0, 4.0, 2.0, 1e-5};
  const at::Tensor anchor = rows({{0, 0, 0}});
  const at::Tensor code = encode_box_targets(anchor, rows({{5, 10, 4, 6, 0, -1, 0}}), params);
  // diagonal sqrt(9 + 16) = 5; sizes 0 and -1 clamp to 1e-5 before the log.
  const at::Tensor expected = rows({{1, 2, 2, std::log(2.0f), std::log(1e-5f / 4.0f), std::log(1e-5f / 2.0f), 1, 0}});
  EXPECT_LT(max_diff(code, expected), 1e-5);
}

TEST(BoxCoder, RoundTrip) {
  at::manual_seed(3);
  const std::int64_t n = 200;
  const at::Tensor anchor = at::randn({n, 3}) * 20;
  at::Tensor box = at::cat({anchor + at::randn({n, 3}), at::rand({n, 3}) * 5 + 0.1, (at::rand({n, 1}) * 2 - 1) * (kPi - 1e-3)}, 1);
  for (const BoxCoderParams& params : {BoxCoderParams{}, BoxCoderParams{3.9, 1.6, 1.56, 1e-5}}) {
    const at::Tensor decoded = decode_box_targets(anchor, encode_box_targets(anchor, box, params), params);
    EXPECT_LT(max_diff(decoded, box), 1e-4);
  }
  // A prediction's (cos, sin) need not be unit length; the heading is its angle.
  at::Tensor code = encode_box_targets(anchor.slice(0, 0, 1), box.slice(0, 0, 1));
  code.slice(1, 6, 8).mul_(3.0);
  EXPECT_NEAR(decode_box_targets(anchor.slice(0, 0, 1), code)[0][6].item<double>(), box[0][6].item<double>(), 1e-5);
}

TEST(BoxCoder, RejectsBadShapesAndParams) {
  EXPECT_THROW(encode_box_targets(at::zeros({2, 3}), at::zeros({3, 7})), Error);
  EXPECT_THROW(encode_box_targets(at::zeros({2, 2}), at::zeros({2, 7})), Error);
  EXPECT_THROW(encode_box_targets(at::zeros({2, 3}), at::zeros({2, 6})), Error);
  EXPECT_THROW(decode_box_targets(at::zeros({2, 3}), at::zeros({2, 7})), Error);
  EXPECT_THROW(encode_box_targets(at::zeros({1, 3}), at::ones({1, 7}), BoxCoderParams{0.0, 1.0, 1.0, 1e-5}), UsageError);
  EXPECT_THROW(encode_box_targets(at::zeros({1, 3}), at::ones({1, 7}), BoxCoderParams{1.0, NAN, 1.0, 1e-5}), UsageError);
  EXPECT_EQ(encode_box_targets(at::zeros({0, 3}), at::zeros({0, 7})).sizes(), (at::IntArrayRef{0, 8}));
  try {
    encode_box_targets(at::zeros({5, 3}), at::zeros({4, 7}));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("5 rows"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------- losses

TEST(SmoothL1, HandValues) {
  const double beta = 1.0 / 9.0;
  const at::Tensor pred = rows({{0.05f, 1.0f, -0.2f, 0.0f}});
  const at::Tensor target = rows({{0.0f, 0.0f, 0.0f, 0.0f}});
  const at::Tensor l = smooth_l1(pred, target, beta);
  EXPECT_NEAR(l[0][0].item<double>(), 0.5 * 0.05 * 0.05 / beta, 1e-7);
  EXPECT_NEAR(l[0][1].item<double>(), 1.0 - 0.5 * beta, 1e-7);
  EXPECT_NEAR(l[0][2].item<double>(), 0.2 - 0.5 * beta, 1e-7);
  EXPECT_EQ(l[0][3].item<double>(), 0.0);
  // Continuous at |d| = beta, and beta = 0 is L1.
  EXPECT_NEAR(smooth_l1(rows({{static_cast<float>(beta)}}), rows({{0}}), beta).item<double>(), 0.5 * beta, 1e-7);
  EXPECT_NEAR(smooth_l1(pred, target, 0.0)[0][2].item<double>(), 0.2, 1e-7);
  EXPECT_TRUE(std::isnan(smooth_l1(rows({{NAN}}), rows({{0}}), beta).item<double>()));
  EXPECT_THROW(smooth_l1(pred, rows({{0, 0, 0}}), beta), Error);
  EXPECT_THROW(smooth_l1(pred, target, -1.0), UsageError);
}

TEST(BoxRegressionLoss, SumOverRowsAndCodesByNormaliser) {
  at::Tensor pred = at::zeros({3, 8});
  pred[0][0] = 1.0;  // 1 - 1/18
  pred[2][7] = 0.1;  // 0.5 * 0.01 * 9
  const at::Tensor target = at::zeros({3, 8});
  const double sum = (1.0 - 0.5 / 9.0) + 0.5 * 0.01 * 9.0;
  EXPECT_NEAR(box_regression_loss(pred, target, 4.0).item<double>(), sum / 4.0, 1e-6);
  EXPECT_NEAR(box_regression_loss(pred, target, 0.0).item<double>(), sum, 1e-6);  // at least 1
  EXPECT_EQ(box_regression_loss(at::zeros({0, 8}), at::zeros({0, 8}), 0.0).item<double>(), 0.0);
  EXPECT_THROW(box_regression_loss(at::zeros({3, 7}), at::zeros({3, 7}), 1.0), Error);
  EXPECT_THROW(box_regression_loss(pred, at::zeros({2, 8}), 1.0), Error);
}

TEST(InfoNce, HandValues) {
  // Row 0: q = k, both negatives orthogonal or opposite; row 1: q matches a negative better than its key.
  at::Tensor q = rows({{3, 0}, {0, 2}}).requires_grad_(true);  // not unit: normalised inside
  const at::Tensor k = rows({{1, 0}, {1, 0}}).requires_grad_(true);
  const at::Tensor queue = rows({{0, 1}, {-1, 0}});
  const double tau = 0.5;
  const InfoNceResult r = info_nce(q, k, queue, tau);
  const double row0 = -std::log(std::exp(2.0) / (std::exp(2.0) + std::exp(0.0) + std::exp(-2.0)));
  const double row1 = -std::log(std::exp(0.0) / (std::exp(0.0) + std::exp(2.0) + std::exp(0.0)));
  EXPECT_NEAR(r.loss_sum.item<double>(), row0 + row1, 1e-5);
  EXPECT_EQ(r.count, 2);
  EXPECT_EQ(r.correct.item<double>(), 1.0);
  r.loss_sum.backward();
  ASSERT_TRUE(q.grad().defined());
  EXPECT_GT(q.grad().abs().sum().item<double>(), 0.0);
  EXPECT_FALSE(k.grad().defined());  // keys are constants of the loss
}

TEST(InfoNce, CosineDiagnostics) {
  // Row 0 matches its key (cos 1) and sees negatives at 0 and 0.6 (mean 0.3); row 1 is orthogonal to its key and
  // sees negatives at 1 and 0.8 (mean 0.9).
  const at::Tensor q = rows({{2, 0}, {0, 1}}), k = rows({{1, 0}, {3, 0}});
  const at::Tensor queue = rows({{0, 1}, {0.6F, 0.8F}});
  const InfoNceResult r = info_nce(q, k, queue, 0.1);
  EXPECT_NEAR(r.positive_cosine_sum.item<double>(), 1.0, 1e-6);
  EXPECT_NEAR(r.negative_cosine_sum.item<double>(), 1.2, 1e-6);
  EXPECT_FALSE(r.positive_cosine_sum.requires_grad());
  const InfoNceResult no_queue = info_nce(q, k, at::Tensor(), 0.1);
  EXPECT_EQ(no_queue.negative_cosine_sum.item<double>(), 0.0);
  EXPECT_NEAR(no_queue.positive_cosine_sum.item<double>(), 1.0, 1e-6);
  const InfoNceResult empty = info_nce(at::zeros({0, 2}), at::zeros({0, 2}), queue, 0.1);
  EXPECT_EQ(empty.positive_cosine_sum.item<double>(), 0.0);
  EXPECT_EQ(empty.negative_cosine_sum.item<double>(), 0.0);
}

// ---------------------------------------------------------------------------------------------- embedding spread

TEST(EmbeddingSpread, HandValues) {
  // Orthonormal rows: no shared direction; centred, 4 orthonormal points span a 3-dimensional simplex equally.
  const EmbeddingSpread basis = embedding_spread(at::eye(4));
  EXPECT_EQ(basis.rows, 4);
  EXPECT_NEAR(basis.mean_cosine, 0.0, 1e-9);
  EXPECT_NEAR(basis.effective_rank, 3.0, 1e-6);
  // One direction, rows of any length: full agreement, rank 1.
  const EmbeddingSpread same = embedding_spread(rows({{1, 2, 0}, {3, 6, 0}, {0.5F, 1, 0}}));
  EXPECT_NEAR(same.mean_cosine, 1.0, 1e-9);
  EXPECT_NEAR(same.effective_rank, 1.0, 1e-9);
  // Two opposite rows: cosine -1, one axis.
  const EmbeddingSpread opposite = embedding_spread(rows({{1, 0}, {-2, 0}}));
  EXPECT_NEAR(opposite.mean_cosine, -1.0, 1e-9);
  EXPECT_NEAR(opposite.effective_rank, 1.0, 1e-6);
  // Lengths do not matter: the rows are normalised first.
  const at::Tensor x = at::randn({50, 8}, at::TensorOptions().dtype(at::kDouble));
  const at::Tensor scaled = x * (at::rand({50, 1}, at::TensorOptions().dtype(at::kDouble)) * 10 + 0.1);
  EXPECT_NEAR(embedding_spread(x).mean_cosine, embedding_spread(scaled).mean_cosine, 1e-9);
  EXPECT_NEAR(embedding_spread(x).effective_rank, embedding_spread(scaled).effective_rank, 1e-9);
  // The pairwise mean equals the explicit N x N computation.
  const at::Tensor u = x / x.norm(2, {1}, true);
  const at::Tensor gram = u.matmul(u.t());
  const double explicit_mean = (gram.sum().item<double>() - gram.trace().item<double>()) / (50.0 * 49.0);
  EXPECT_NEAR(embedding_spread(x).mean_cosine, explicit_mean, 1e-9);
}

TEST(EmbeddingSpread, RandomAndCollapsedClouds) {
  at::manual_seed(5);
  // Isotropic: cosines average out, the rank approaches the width.
  const EmbeddingSpread iso = embedding_spread(at::randn({2000, 16}));
  EXPECT_LT(std::abs(iso.mean_cosine), 0.01);
  EXPECT_GT(iso.effective_rank, 15.0);
  EXPECT_LE(iso.effective_rank, 16.0 + 1e-6);
  // Every row near one direction (plus small noise in 2 of 16 dimensions): high agreement, rank about 2.
  at::Tensor collapsed = at::zeros({500, 16});
  collapsed.select(1, 0).fill_(1.0);
  collapsed.slice(1, 1, 3).copy_(0.05 * at::randn({500, 2}));
  const EmbeddingSpread c = embedding_spread(collapsed);
  EXPECT_GT(c.mean_cosine, 0.99);
  EXPECT_LT(c.effective_rank, 2.5);
}

TEST(EmbeddingSpread, EdgeCasesAndErrors) {
  EXPECT_EQ(embedding_spread(at::zeros({0, 4})).rows, 0);
  const EmbeddingSpread one = embedding_spread(at::ones({1, 4}));
  EXPECT_EQ(one.rows, 1);
  EXPECT_EQ(one.mean_cosine, 0.0);
  EXPECT_EQ(one.effective_rank, 0.0);
  // Zero rows count but add no similarity.
  EXPECT_NEAR(embedding_spread(rows({{1, 0}, {1, 0}, {0, 0}})).mean_cosine, 2.0 / 6.0, 1e-9);
  EXPECT_THROW(embedding_spread(at::ones({4})), Error);
  EXPECT_THROW(embedding_spread(at::ones({2, 2}, at::kLong)), Error);
  EXPECT_THROW(embedding_spread(rows({{1, 0}, {NAN, 0}})), Error);
  EXPECT_THROW(embedding_spread(rows({{1, 0}, {INFINITY, 0}})), Error);
}

TEST(InfoNce, EmptyBatchEmptyQueueAndErrors) {
  const at::Tensor q0 = at::zeros({0, 4}).requires_grad_(true);
  const InfoNceResult empty = info_nce(q0, at::zeros({0, 4}), at::randn({8, 4}), 0.1);
  EXPECT_EQ(empty.count, 0);
  EXPECT_EQ(empty.loss_sum.item<double>(), 0.0);
  EXPECT_TRUE(empty.loss_sum.requires_grad());
  empty.loss_sum.backward();  // still part of the graph
  // Without negatives the positive is the only logit: loss 0, always correct.
  const InfoNceResult alone = info_nce(at::randn({3, 4}), at::randn({3, 4}), at::Tensor(), 0.1);
  EXPECT_NEAR(alone.loss_sum.item<double>(), 0.0, 1e-6);
  EXPECT_EQ(alone.correct.item<double>(), 3.0);
  EXPECT_THROW(info_nce(at::randn({3, 4}), at::randn({2, 4}), at::randn({8, 4}), 0.1), Error);
  EXPECT_THROW(info_nce(at::randn({3, 4}), at::randn({3, 4}), at::randn({8, 5}), 0.1), Error);
  EXPECT_THROW(info_nce(at::randn({3, 4}), at::randn({3, 4}), at::randn({8, 4}), 0.0), UsageError);
  // A zero query row (segment without voxels) stays finite.
  EXPECT_TRUE(std::isfinite(info_nce(at::zeros({1, 4}), at::randn({1, 4}), at::randn({8, 4}), 0.1).loss_sum.item<double>()));
}

// ---------------------------------------------------------------------------------------------- queue

TEST(MoCoQueue, InitialKeysAreSeededUnitVectors) {
  MoCoQueue a(16, 4, 7), b(16, 4, 7), c(16, 4, 8);
  EXPECT_TRUE(at::equal(a->keys(), b->keys()));
  EXPECT_FALSE(at::equal(a->keys(), c->keys()));
  EXPECT_LT(max_diff(a->keys().norm(2, {1}), at::ones({16})), 1e-5);
  EXPECT_EQ(a->write_position(), 0);
  EXPECT_THROW(MoCoQueue(0, 4), UsageError);
  EXPECT_THROW(MoCoQueue(4, 0), UsageError);
}

TEST(MoCoQueue, RingWritesWrapAndKeepTheLastK) {
  const std::int64_t K = 5;
  MoCoQueue queue(K, 2, 1);
  at::Tensor expected = queue->keys().clone();
  std::int64_t pointer = 0;
  // Reference: write row by row.
  const auto reference = [&](const at::Tensor& keys) {
    for (std::int64_t i = 0; i < keys.size(0); ++i) {
      expected[pointer].copy_(keys[i]);
      pointer = (pointer + 1) % K;
    }
  };
  int counter = 0;
  const auto batch = [&](std::int64_t n) {
    at::Tensor t = at::zeros({n, 2});
    for (std::int64_t i = 0; i < n; ++i) t[i][0] = ++counter;
    return t;
  };
  for (std::int64_t n : {3, 3, 0, 7, 5, 12, 1}) {
    const at::Tensor keys = batch(n);
    queue->enqueue(keys);
    reference(keys);
    EXPECT_TRUE(at::equal(queue->keys(), expected)) << "after a batch of " << n;
    EXPECT_EQ(queue->write_position(), pointer) << "after a batch of " << n;
  }
  // After the batch of 12 followed by one row, the newest 5 values are the last ones written.
  EXPECT_EQ(queue->keys()[(pointer + K - 1) % K][0].item<float>(), static_cast<float>(counter));
  EXPECT_THROW(queue->enqueue(at::zeros({2, 3})), Error);
}

TEST(MoCoQueue, SaveAndLoadKeepKeysAndPointer) {
  MoCoQueue queue(6, 3, 1);
  queue->enqueue(at::ones({4, 3}));
  std::stringstream stream;
  torch::save(queue, stream);
  MoCoQueue restored(6, 3, 99);
  torch::load(restored, stream);
  EXPECT_TRUE(at::equal(restored->keys(), queue->keys()));
  EXPECT_EQ(restored->write_position(), 4);
  restored->enqueue(at::zeros({3, 3}));  // wraps from 4: rows 4, 5, 0
  EXPECT_EQ(restored->write_position(), 1);
  EXPECT_EQ(restored->keys()[0].abs().sum().item<double>(), 0.0);
  EXPECT_EQ(restored->keys()[1].sum().item<double>(), 3.0);
}

// ---------------------------------------------------------------------------------------------- EMA

TEST(Ema, CopyThenMovingAverage) {
  at::manual_seed(4);
  BoxHead query(BoxHeadConfig{6, 5, 8, 0.1, 1e-5});
  BoxHead key(BoxHeadConfig{6, 5, 8, 0.1, 1e-5});
  copy_module_state(*key, *query);
  for (const auto& p : key->named_parameters()) {
    EXPECT_TRUE(at::equal(p.value(), *query->named_parameters().find(p.key()))) << p.key();
    EXPECT_FALSE(p.value().requires_grad()) << p.key();
  }
  // The key's own BN statistics: run the key once so they differ from the query's.
  key->train();
  key->forward(at::randn({10, 6}) + 3.0, local_collectives());
  const at::Tensor key_running_mean = key->named_buffers()["bn1.running_mean"].clone();

  std::vector<at::Tensor> before;
  for (const at::Tensor& p : key->parameters()) before.push_back(p.clone());
  {
    at::NoGradGuard no_grad;
    for (at::Tensor p : query->parameters()) p.add_(at::randn_like(p));
  }
  ema_update(*key, *query, 0.9);
  const auto q = query->parameters();
  const auto k = key->parameters();
  for (std::size_t i = 0; i < k.size(); ++i) EXPECT_LT(max_diff(k[i], 0.9 * before[i] + 0.1 * q[i]), 1e-6);
  EXPECT_TRUE(at::equal(key->named_buffers()["bn1.running_mean"], key_running_mean));  // buffers untouched
  ema_update(*key, *query, 0.0);  // m = 0 copies
  for (std::size_t i = 0; i < k.size(); ++i) EXPECT_TRUE(at::equal(k[i], q[i]));
  EXPECT_THROW(ema_update(*key, *query, 1.5), UsageError);
  BoxHead other(BoxHeadConfig{6, 7, 8, 0.1, 1e-5});
  EXPECT_THROW(ema_update(*other, *query, 0.9), Error);
  EXPECT_THROW(copy_module_state(*other, *query), Error);
}

// ---------------------------------------------------------------------------------------------- batch norm

// A stand-in for two ranks holding identical data: every reduction doubles.
class MirroredPair : public Collectives {
 public:
  int world_size() const override { return 2; }
  at::Tensor all_reduce_sum(const at::Tensor& t) const override { return t * 2; }
  at::Tensor all_reduce_sum_differentiable(const at::Tensor& t) const override { return t * 2; }
};

TEST(SyncedBatchNorm, EqualsBatchNorm1dInTrainAndEval) {
  at::manual_seed(5);
  SyncedBatchNorm1d synced(6, 0.1, 1e-5);
  torch::nn::BatchNorm1d reference(torch::nn::BatchNorm1dOptions(6).momentum(0.1).eps(1e-5));
  {
    at::NoGradGuard no_grad;
    const at::Tensor w = at::rand({6}) + 0.5, b = at::randn({6});
    synced->weight().copy_(w);
    reference->weight.copy_(w);
    synced->bias().copy_(b);
    reference->bias.copy_(b);
  }
  for (int step = 0; step < 3; ++step) {
    const at::Tensor x = (at::randn({37, 6}) * 2 + 5).requires_grad_(true);
    const at::Tensor x2 = x.detach().clone().requires_grad_(true);
    const at::Tensor y = synced->forward(x, local_collectives());
    const at::Tensor y_ref = reference->forward(x2);
    EXPECT_LT(max_diff(y, y_ref), 1e-4) << "step " << step;
    const at::Tensor g = at::randn({37, 6});
    (y * g).sum().backward();
    (y_ref * g).sum().backward();
    EXPECT_LT(max_diff(x.grad(), x2.grad()), 1e-4);
    EXPECT_LT(max_diff(synced->weight().grad(), reference->weight.grad()), 1e-3);
    EXPECT_LT(max_diff(synced->bias().grad(), reference->bias.grad()), 1e-4);
    EXPECT_LT(max_diff(synced->running_mean(), reference->running_mean), 1e-5);
    EXPECT_LT(max_diff(synced->running_var(), reference->running_var), 1e-4);
  }
  synced->eval();
  reference->eval();
  const at::Tensor x = at::randn({9, 6}) + 5;
  EXPECT_LT(max_diff(synced->forward(x, local_collectives()), reference->forward(x)), 1e-5);
}

TEST(SyncedBatchNorm, CountTravelsThroughTheCollective) {
  at::manual_seed(6);
  SyncedBatchNorm1d single(3), pair(3);
  const at::Tensor x = at::randn({5, 3});
  const at::Tensor y1 = single->forward(x, local_collectives());
  const at::Tensor y2 = pair->forward(x, MirroredPair());
  EXPECT_LT(max_diff(y1, y2), 1e-5);  // same mean and biased variance
  // Unbiased running variance: n / (n - 1) with n = 5 locally, 10 over the pair.
  const at::Tensor biased = x.var(0, /*unbiased=*/false);
  EXPECT_LT(max_diff(single->running_var(), 0.9 + 0.1 * biased * 5.0 / 4.0), 1e-5);
  EXPECT_LT(max_diff(pair->running_var(), 0.9 + 0.1 * biased * 10.0 / 9.0), 1e-5);
}

TEST(SyncedBatchNorm, OneRowAndNoRows) {
  SyncedBatchNorm1d bn(4);
  const at::Tensor one = at::randn({1, 4}).requires_grad_(true);
  const at::Tensor y = bn->forward(one, local_collectives());
  EXPECT_TRUE(at::isfinite(y).all().item<bool>());
  EXPECT_LT(max_diff(y, bn->bias().detach().unsqueeze(0)), 1e-6);  // the row is its own mean
  y.sum().backward();
  EXPECT_TRUE(at::isfinite(one.grad()).all().item<bool>());
  EXPECT_TRUE(at::equal(bn->running_mean(), at::zeros({4})));  // no update from one row
  EXPECT_TRUE(at::equal(bn->running_var(), at::ones({4})));
  EXPECT_EQ(bn->forward(at::zeros({0, 4}), local_collectives()).size(0), 0);
  EXPECT_THROW(bn->forward(at::zeros({3, 5}), local_collectives()), Error);
  EXPECT_THROW(SyncedBatchNorm1d(0), UsageError);
}

// ---------------------------------------------------------------------------------------------- heads

TEST(ProjectionHead, PoolsPerGroupAndSkipsUnassignedRows) {
  at::manual_seed(7);
  ProjectionHead head(ProjectionHeadConfig{4, 8, 5, 0.4});
  head->eval();  // no dropout
  at::Tensor features = at::randn({6, 4});
  const at::Tensor group = at::tensor({0, 0, -1, 1, 1, -1}, at::kLong);
  const at::Tensor out = head->forward(features, group, 3);
  ASSERT_EQ(out.sizes(), (at::IntArrayRef{3, 5}));
  features[2].fill_(100.0);  // an unassigned row cannot win a max
  EXPECT_TRUE(at::equal(head->forward(features, group, 3), out));
  features[0].fill_(100.0);
  EXPECT_FALSE(at::equal(head->forward(features, group, 3).slice(0, 0, 1), out.slice(0, 0, 1)));
  EXPECT_THROW(head->forward(at::randn({6, 3}), group, 3), Error);
  EXPECT_THROW(ProjectionHead(ProjectionHeadConfig{4, 8, 5, 1.0}), UsageError);
}

TEST(BoxHead, ShapesAndGradients) {
  at::manual_seed(8);
  BoxHead head(BoxHeadConfig{6, 16, 8, 0.1, 1e-5});
  const at::Tensor x = at::randn({20, 6}).requires_grad_(true);
  const at::Tensor y = head->forward(x, local_collectives());
  ASSERT_EQ(y.sizes(), (at::IntArrayRef{20, 8}));
  y.square().sum().backward();
  for (const auto& p : head->named_parameters()) EXPECT_TRUE(p.value().grad().defined()) << p.key();
  EXPECT_THROW(head->forward(at::randn({3, 5}), local_collectives()), Error);
  EXPECT_EQ(head->forward(at::randn({1, 6}), local_collectives()).sizes(), (at::IntArrayRef{1, 8}));  // one voxel
}

TEST(DeltaHeads, TargetsAndShapes) {
  const at::Tensor q = rows({{0, 0, 0, 4, 2, 1, static_cast<float>(kPi / 2)}});
  const at::Tensor k = rows({{5, 5, 5, 2, 2, 1, 0}});
  const at::Tensor t = delta_targets(q, k);
  EXPECT_LT(max_diff(t, rows({{0, 1, 2}})), 1e-6);
  EXPECT_THROW(delta_targets(q, rows({{0, 0, 0, 1, 1, 1}})), Error);
  DeltaHeads heads(DeltaHeadsConfig{5, 7});
  EXPECT_EQ(heads->forward(at::randn({3, 5}), at::randn({3, 5})).sizes(), (at::IntArrayRef{3, kDeltaCodeSize}));
  EXPECT_EQ(heads->forward(at::randn({0, 5}), at::randn({0, 5})).sizes(), (at::IntArrayRef{0, kDeltaCodeSize}));
  EXPECT_THROW(heads->forward(at::randn({3, 5}), at::randn({2, 5})), Error);
}

// ---------------------------------------------------------------------------------------------- config

TEST(PretrainModelConfig, PresetsFollowTheDigest) {
  const auto sc = PretrainModelConfig::sc(), psa_sc = PretrainModelConfig::psa_sc(), dc = PretrainModelConfig::dc(), psa_dc = PretrainModelConfig::psa_dc(),
             delta = PretrainModelConfig::sc_delta();
  EXPECT_EQ(sc.pooling, ContrastPooling::cluster);
  EXPECT_DOUBLE_EQ(sc.temperature, 0.04);
  EXPECT_EQ(sc.queue_size, 65536);
  EXPECT_FALSE(sc.box_regression);
  EXPECT_TRUE(psa_sc.box_regression);
  EXPECT_DOUBLE_EQ(psa_sc.box_weight, 0.5);
  EXPECT_DOUBLE_EQ(psa_sc.smooth_l1_beta, 1.0 / 9.0);
  EXPECT_EQ(dc.pooling, ContrastPooling::scene);
  EXPECT_DOUBLE_EQ(dc.temperature, 0.1);
  EXPECT_EQ(dc.queue_size, 8152);
  EXPECT_FALSE(dc.box_regression);
  EXPECT_TRUE(psa_dc.box_regression);
  EXPECT_EQ(psa_dc.pooling, ContrastPooling::scene);
  EXPECT_TRUE(delta.delta_heads);
  EXPECT_DOUBLE_EQ(delta.delta_weight, 0.5);
  EXPECT_FALSE(delta.box_regression);
  EXPECT_DOUBLE_EQ(psa_sc.moco_momentum, 0.999);
  EXPECT_EQ(psa_sc.backbone, MinkUNetConfig::reference(4));
  for (const std::string& name : PretrainModelConfig::preset_names()) {
    EXPECT_EQ(PretrainModelConfig::preset(name).method, name);
    EXPECT_NO_THROW(PretrainModelConfig::preset(name).validate());
  }
  EXPECT_THROW(PretrainModelConfig::preset("simclr"), UsageError);
  EXPECT_EQ(parse_contrast_pooling("scene"), ContrastPooling::scene);
  EXPECT_THROW(parse_contrast_pooling("voxel"), UsageError);
}

TEST(PretrainModelConfig, ValidateNamesTheField) {
  const auto expect_field = [](PretrainModelConfig c, const std::string& field) {
    try {
      c.validate();
      ADD_FAILURE() << field << " accepted";
    } catch (const UsageError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  PretrainModelConfig c;
  c.temperature = 0;
  expect_field(c, "temperature");
  c = {};
  c.queue_size = 0;
  expect_field(c, "queue_size");
  c = {};
  c.dropout = 1.0;
  expect_field(c, "dropout");
  c = {};
  c.moco_momentum = -0.1;
  expect_field(c, "moco_momentum");
  c = {};
  c.box_weight = NAN;
  expect_field(c, "box_weight");
  c = {};
  c.backbone.in_channels = 2;
  expect_field(c, "in_channels");
}

}  // namespace
}  // namespace psa::trainer
