// The full pretraining model on hand-built batches: losses and gradients, the foreground-only box loss,
// MoCo bookkeeping (EMA, queue), edge-case batches, save/load, determinism and a loss that falls.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/optim/sgd.h>
#include <torch/serialize.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>
#include <vector>

#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/trainer/ssl/pretrain_model.hpp"
#include "synthetic_pretrain_batch.hpp"
#include "test_support.hpp"

namespace psa::trainer {
namespace {

using test_util::make_synthetic_batch;
using test_util::SyntheticBatchParams;

PretrainModelConfig tiny(PretrainModelConfig c, double dropout = 0.4) {
  c.backbone = MinkUNetConfig::tiny(4);
  c.queue_size = 64;
  c.dropout = dropout;
  return c;
}

std::int64_t foreground(const PretrainBatch& b) {
  std::int64_t n = 0;
  for (const auto* view : {&b.query, &b.key})
    for (std::int64_t s : view->voxel_segment) n += s >= 0;
  return n;
}

TEST(PretrainModel, ForwardBackwardReachesQueryNotKey) {
  at::manual_seed(11);
  PretrainModel model(tiny(PretrainModelConfig::psa_sc()));
  model->train();
  const PretrainBatch batch = make_synthetic_batch();
  const PretrainStepOutput out = model->forward(batch);
  ASSERT_TRUE(out.loss.defined());
  EXPECT_TRUE(std::isfinite(out.loss.item<double>()));
  EXPECT_NEAR(out.loss.item<double>(), out.loss_total, 1e-4 * std::abs(out.loss_total));  // one rank: plain means
  // Key = query at start and the views are alike, so the positive dominates random negatives: loss near 0.
  EXPECT_GE(out.loss_contrastive, 0.0);
  EXPECT_LT(out.loss_contrastive, 1.0);
  EXPECT_GT(out.accuracy, 0.99);
  EXPECT_GT(out.loss_box, 0.0);
  EXPECT_NEAR(out.loss_total, out.loss_contrastive + 0.5 * out.loss_box, 1e-9);
  EXPECT_EQ(out.segments, 6);
  EXPECT_EQ(out.foreground_voxels, foreground(batch));
  EXPECT_EQ(out.query_voxels, batch.query.scenes[0].voxels() + batch.query.scenes[1].voxels());
  EXPECT_EQ(out.keys.sizes(), (at::IntArrayRef{6, 128}));
  EXPECT_FALSE(out.keys.requires_grad());
  EXPECT_FALSE(out.contrastive_skipped);
  out.loss.backward();
  for (const auto& p : model->backbone()->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_TRUE(at::isfinite(p.value().grad()).all().item<bool>()) << p.key();
  }
  EXPECT_GT(model->backbone()->named_parameters()["stem1.conv.weight"].grad().abs().sum().item<double>(), 0.0);
  for (const auto& p : model->named_parameters()) {
    const bool key_side = p.key().rfind("key_", 0) == 0;
    EXPECT_EQ(p.value().requires_grad(), !key_side) << p.key();
    if (key_side) {
      EXPECT_FALSE(p.value().grad().defined()) << p.key();
    }
  }
  // trainable_parameters is exactly the query side plus heads.
  std::size_t query_side = 0;
  for (const auto& p : model->named_parameters()) query_side += p.key().rfind("key_", 0) != 0;
  EXPECT_EQ(model->trainable_parameters().size(), query_side);
}

TEST(PretrainModel, BoxLossSeesOnlyForegroundVoxels) {
  at::manual_seed(12);
  PretrainModel model(tiny(PretrainModelConfig::psa_sc(), /*dropout=*/0.0));
  model->train();
  PretrainBatch batch = make_synthetic_batch();
  const double base = model->forward(batch).loss_box;
  // A background voxel's box entry (NaN) replaced by numbers: nothing changes.
  std::size_t background = 0, fg = 0;
  while (batch.query.voxel_segment[background] >= 0) ++background;
  while (batch.query.voxel_segment[fg] < 0) ++fg;
  for (int k = 0; k < kBoxValues; ++k) batch.query.voxel_box[background * kBoxValues + static_cast<std::size_t>(k)] = 50.0f;
  EXPECT_DOUBLE_EQ(model->forward(batch).loss_box, base);
  // Moving one foreground voxel's box changes the loss.
  batch.query.voxel_box[fg * kBoxValues] += 5.0f;
  EXPECT_GT(std::abs(model->forward(batch).loss_box - base), 1e-6);
}

// Box loss and its gradient on the backbone with the head on foreground rows only, or on every row.
std::pair<double, at::Tensor> box_loss_and_gradient(const PretrainBatch& batch, bool foreground_only) {
  PretrainModelConfig c = tiny(PretrainModelConfig::psa_sc(), /*dropout=*/0.0);
  c.box_head_foreground_only = foreground_only;
  c.contrastive_weight = 0.0;
  at::manual_seed(21);
  PretrainModel model(c);
  model->train();
  const PretrainStepOutput out = model->forward(batch);
  out.loss.backward();
  return {out.loss_box, model->trainable_parameters().front().grad().clone()};
}

TEST(PretrainModel, BoxHeadOnForegroundRowsOnly) {
  // With background voxels the two modes differ only through the head's batch-norm statistics.
  const PretrainBatch with_ground = make_synthetic_batch();
  ASSERT_LT(foreground(with_ground), static_cast<std::int64_t>(with_ground.query.voxel_segment.size() + with_ground.key.voxel_segment.size()));
  const auto [fg_loss, fg_grad] = box_loss_and_gradient(with_ground, true);
  const auto [all_loss, all_grad] = box_loss_and_gradient(with_ground, false);
  EXPECT_TRUE(std::isfinite(fg_loss) && std::isfinite(all_loss));
  EXPECT_GT(std::abs(fg_loss - all_loss), 1e-6);
  EXPECT_GT(fg_grad.abs().sum().item<double>(), 0.0);
  // Without background every row is foreground: the same rows in the same order, so the same numbers.
  SyntheticBatchParams objects_only;
  objects_only.ground_extent = -1.0;
  const PretrainBatch no_ground = make_synthetic_batch(objects_only);
  ASSERT_EQ(foreground(no_ground), static_cast<std::int64_t>(no_ground.query.voxel_segment.size() + no_ground.key.voxel_segment.size()));
  const auto [only_loss, only_grad] = box_loss_and_gradient(no_ground, true);
  const auto [every_loss, every_grad] = box_loss_and_gradient(no_ground, false);
  EXPECT_EQ(only_loss, every_loss);
  EXPECT_TRUE(at::equal(only_grad, every_grad));
}

TEST(PretrainModel, AfterStepMovesKeyAndFillsQueue) {
  at::manual_seed(13);
  PretrainModelConfig config = tiny(PretrainModelConfig::psa_sc());
  config.moco_momentum = 0.9;
  PretrainModel model(config);
  model->train();
  torch::optim::SGD sgd(model->trainable_parameters(), torch::optim::SGDOptions(0.1));
  const PretrainBatch batch = make_synthetic_batch();
  const PretrainStepOutput out = model->forward(batch);
  const at::Tensor key_before = model->key_backbone()->named_parameters()["stem1.conv.weight"].clone();
  EXPECT_TRUE(at::equal(key_before, model->backbone()->named_parameters()["stem1.conv.weight"]));  // key = query at start
  sgd.zero_grad();
  out.loss.backward();
  sgd.step();
  model->after_step(out);
  const at::Tensor query_after = model->backbone()->named_parameters()["stem1.conv.weight"];
  const at::Tensor key_after = model->key_backbone()->named_parameters()["stem1.conv.weight"];
  EXPECT_FALSE(at::equal(key_after, key_before));
  EXPECT_LT((key_after - (0.9 * key_before + 0.1 * query_after)).abs().max().item<double>(), 1e-6);
  EXPECT_EQ(model->queue()->write_position(), 6);
  EXPECT_TRUE(at::equal(model->queue()->keys().slice(0, 0, 6), out.keys));
  // The queue now holds the batch's own keys, which are negatives as close as the positives: the loss rises.
  const PretrainStepOutput again = model->forward(batch);
  EXPECT_GT(again.loss_contrastive, std::log(2.0));
  EXPECT_GT(again.loss_contrastive, out.loss_contrastive + 0.5);
  EXPECT_THROW(model->after_step(PretrainStepOutput{}), Error);
}

TEST(PretrainModel, ScenePoolingContrastsScenes) {
  at::manual_seed(14);
  PretrainModel model(tiny(PretrainModelConfig::psa_dc()));
  model->train();
  const PretrainStepOutput out = model->forward(make_synthetic_batch());
  EXPECT_EQ(out.segments, 2);
  EXPECT_EQ(out.keys.size(0), 2);
  EXPECT_GT(out.loss_box, 0.0);
  EXPECT_TRUE(std::isfinite(out.loss.item<double>()));
  model->after_step(out);
  EXPECT_EQ(model->queue()->write_position(), 2);
}

TEST(PretrainModel, DeltaHeadsAddTheirLoss) {
  at::manual_seed(15);
  PretrainModel model(tiny(PretrainModelConfig::sc_delta()));
  model->train();
  const PretrainStepOutput out = model->forward(make_synthetic_batch());
  EXPECT_GT(out.loss_delta, 0.0);
  EXPECT_EQ(out.loss_box, 0.0);
  EXPECT_NEAR(out.loss_total, out.loss_contrastive + 0.5 * out.loss_delta, 1e-9);
  out.loss.backward();
  PretrainModelConfig bad = tiny(PretrainModelConfig::sc_delta());
  bad.pooling = ContrastPooling::scene;
  EXPECT_THROW(PretrainModel{bad}, UsageError);
}

TEST(PretrainModel, BatchWithoutSegmentsDoesNotCrash) {
  at::manual_seed(16);
  PretrainModel model(tiny(PretrainModelConfig::psa_sc()));
  model->train();
  PretrainBatch batch = make_synthetic_batch();
  batch.segment_count = 0;
  batch.query.segment_box.clear();
  batch.key.segment_box.clear();
  for (auto* view : {&batch.query, &batch.key}) {
    std::fill(view->voxel_segment.begin(), view->voxel_segment.end(), -1);
    std::fill(view->voxel_box.begin(), view->voxel_box.end(), std::numeric_limits<float>::quiet_NaN());
  }
  const PretrainStepOutput out = model->forward(batch);
  EXPECT_TRUE(out.contrastive_skipped);
  EXPECT_EQ(out.segments, 0);
  EXPECT_EQ(out.foreground_voxels, 0);
  EXPECT_EQ(out.loss.item<double>(), 0.0);
  EXPECT_EQ(model->batches_without_segments(), 1);
  out.loss.backward();  // connected, zero gradients
  model->after_step(out);
  EXPECT_EQ(model->queue()->write_position(), 0);
}

TEST(PretrainModel, TinyScenesGiveFiniteLosses) {
  at::manual_seed(17);
  PretrainModel model(tiny(PretrainModelConfig::psa_sc()));
  model->train();
  SyntheticBatchParams p;
  p.scenes = 1;
  p.clusters = 1;
  p.points_per_cluster = 1;  // one foreground voxel per view
  p.ground_extent = 0.0;     // one ground voxel
  const PretrainBatch batch = make_synthetic_batch(p);
  ASSERT_EQ(batch.query.scenes[0].voxels(), 2);
  const PretrainStepOutput out = model->forward(batch);
  EXPECT_TRUE(std::isfinite(out.loss.item<double>()));
  EXPECT_EQ(out.foreground_voxels, 2);
  out.loss.backward();
  for (const at::Tensor& p : model->trainable_parameters())
    if (p.grad().defined()) {
      EXPECT_TRUE(at::isfinite(p.grad()).all().item<bool>());
    }
  // The heads' buffers stay finite. (The backbone's are the sparse engine's batch_norm, whose one-row case
  // is not guarded; see the report.)
  for (const auto& b : model->named_buffers())
    if (b.key().rfind("box_head", 0) == 0) {
      EXPECT_TRUE(at::isfinite(b.value()).all().item<bool>()) << b.key();
    }
}

TEST(PretrainModel, EmptySceneAndEmptyBatch) {
  at::manual_seed(24);
  PretrainModel model(tiny(PretrainModelConfig::psa_dc()));
  model->train();
  PretrainBatch batch = make_synthetic_batch();
  // A third scene without any voxel in either view: DC cannot contrast it, the rest goes on.
  batch.query.scenes.emplace_back();
  batch.key.scenes.emplace_back();
  batch.frame_id.push_back("empty");
  const PretrainStepOutput out = model->forward(batch);
  EXPECT_EQ(out.segments, 2);
  EXPECT_TRUE(std::isfinite(out.loss.item<double>()));
  out.loss.backward();
  // A rank whose share of the data is empty still takes part in the step.
  const PretrainStepOutput none = model->forward(PretrainBatch{});
  EXPECT_EQ(none.query_voxels, 0);
  EXPECT_EQ(none.loss.item<double>(), 0.0);
  none.loss.backward();
  model->after_step(none);
}

TEST(PretrainModel, RejectsInconsistentBatches) {
  PretrainModel model(tiny(PretrainModelConfig::psa_sc()));
  const PretrainBatch good = make_synthetic_batch();
  const auto expect_error = [&](PretrainBatch b, const std::string& fragment) {
    try {
      model->forward(b);
      ADD_FAILURE() << "accepted: " << fragment;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  PretrainBatch b = good;
  b.query.voxel_segment.pop_back();
  expect_error(b, "voxel_segment has");
  b = good;
  b.key.voxel_segment[3] = 99;
  expect_error(b, "segment 99");
  b = good;
  std::size_t fg = 0;
  while (b.key.voxel_segment[fg] < 0) ++fg;
  b.key.voxel_box[fg * kBoxValues + 3] = NAN;
  expect_error(b, "non-finite box");
  b = good;
  b.key.scenes.pop_back();
  expect_error(b, "key scenes");
  b = good;
  b.query.segment_box.resize(7);
  expect_error(b, "segment_box");
  // The frame is named for per-voxel problems in the second scene.
  b = good;
  b.query.voxel_segment.back() = -7;
  expect_error(b, "synthetic/1");
}

TEST(PretrainModel, SaveLoadRestoresEverything) {
  at::manual_seed(18);
  PretrainModel model(tiny(PretrainModelConfig::psa_sc(), 0.0));
  model->train();
  const PretrainBatch batch = make_synthetic_batch();
  model->after_step(model->forward(batch));
  std::stringstream stream;
  torch::save(model, stream);
  at::manual_seed(99);
  PretrainModelConfig other = tiny(PretrainModelConfig::psa_sc(), 0.0);
  other.queue_seed = 5;
  PretrainModel restored(other);
  restored->train();
  torch::load(restored, stream);
  EXPECT_EQ(restored->queue()->write_position(), 6);
  EXPECT_TRUE(at::equal(restored->queue()->keys(), model->queue()->keys()));
  EXPECT_DOUBLE_EQ(restored->forward(batch).loss_total, model->forward(batch).loss_total);
}

TEST(PretrainModel, SameSeedSameLosses) {
  const auto run = [] {
    at::manual_seed(19);
    PretrainModel model(tiny(PretrainModelConfig::psa_sc()));
    model->train();
    torch::optim::SGD sgd(model->trainable_parameters(), torch::optim::SGDOptions(0.05));
    std::vector<double> losses;
    const PretrainBatch batch = make_synthetic_batch();
    for (int step = 0; step < 3; ++step) {
      const PretrainStepOutput out = model->forward(batch);
      sgd.zero_grad();
      out.loss.backward();
      sgd.step();
      model->after_step(out);
      losses.push_back(out.loss_total);
    }
    return losses;
  };
  const std::vector<double> a = run(), b = run();
  EXPECT_EQ(a, b);
  EXPECT_NE(a.front(), a.back());  // training moved something
}

TEST(PretrainModel, LossFallsOnAFixedBatch) {
  at::manual_seed(20);
  PretrainModelConfig config = tiny(PretrainModelConfig::psa_sc(), 0.0);
  PretrainModel model(config);
  model->train();
  torch::optim::SGD sgd(model->trainable_parameters(), torch::optim::SGDOptions(0.05).momentum(0.9));
  const PretrainBatch batch = make_synthetic_batch();
  std::vector<double> contrastive, box;
  for (int step = 0; step < 20; ++step) {
    const PretrainStepOutput out = model->forward(batch);
    sgd.zero_grad();
    out.loss.backward();
    sgd.step();
    model->after_step(out);
    contrastive.push_back(out.loss_contrastive);
    box.push_back(out.loss_box);
  }
  for (std::size_t i = 0; i < box.size(); ++i) std::cout << "step " << i << " contrastive " << contrastive[i] << " box " << box[i] << "\n";
  EXPECT_LT(box.back(), 0.7 * box.front());
}

// Two ranks holding identical batches: every sum doubles and every rank's keys arrive twice.
class MirroredPair : public Collectives {
 public:
  int world_size() const override { return 2; }
  at::Tensor all_gather_rows(const at::Tensor& t) const override { return at::cat({t, t}); }
  at::Tensor all_reduce_sum(const at::Tensor& t) const override { return t * 2; }
  at::Tensor all_reduce_sum_differentiable(const at::Tensor& t) const override { return t * 2; }
};

TEST(PretrainModel, GlobalNormalisationMatchesOneRank) {
  const PretrainBatch batch = make_synthetic_batch();
  const auto build = [] {
    at::manual_seed(22);
    PretrainModel model(tiny(PretrainModelConfig::psa_sc(), 0.0));
    model->train();
    return model;
  };
  PretrainModel single = build(), pair = build();
  const PretrainStepOutput one = single->forward(batch);
  const PretrainStepOutput two = pair->forward(batch, MirroredPair());
  // Each rank's loss is scaled by world / global count, so the rank-average of gradients is the global mean.
  EXPECT_NEAR(two.loss.item<double>(), one.loss.item<double>(), 1e-5 * std::abs(one.loss.item<double>()));
  EXPECT_EQ(two.segments, 2 * one.segments);
  EXPECT_EQ(two.foreground_voxels, 2 * one.foreground_voxels);
  EXPECT_NEAR(two.loss_box, one.loss_box, 1e-5 * one.loss_box);
  pair->after_step(two, MirroredPair());
  EXPECT_EQ(pair->queue()->write_position(), 2 * one.segments);
}

TEST(PretrainModel, KeyViewRegressionGradTrainsTheBackboneOnTheKeyHalf) {
  const PretrainBatch batch = make_synthetic_batch();
  const auto run = [&](bool key_grad) {
    at::manual_seed(23);
    PretrainModelConfig c = tiny(PretrainModelConfig::psa_sc(), 0.0);
    c.key_view_regression_grad = key_grad;
    PretrainModel model(c);
    model->train();
    const PretrainStepOutput out = model->forward(batch);
    out.loss.backward();
    return std::make_pair(out.loss_box, model->backbone()->named_parameters()["stem1.conv.weight"].grad().clone());
  };
  const auto [box_reference, grad_reference] = run(false);
  const auto [box_key_grad, grad_key_grad] = run(true);
  // At the start key = query, so the key half's features and the loss agree; only the gradient path differs.
  EXPECT_NEAR(box_key_grad, box_reference, 1e-4 * box_reference);
  EXPECT_GT((grad_key_grad - grad_reference).abs().max().item<double>(), 1e-6);
}

// A real SemanticKITTI frame, cropped to |x|, |y| < crop metres: its labelled instances are the clusters
// (axis-aligned boxes of their points), so the model sees real densities and voxel counts. Empty batch if the
// frame is absent (callers skip first).
PretrainBatch real_frame_batch(const std::filesystem::path& bin, const std::filesystem::path& labels_file, float crop) {
  const PointCloud cloud = data::read_kitti_bin(bin);
  const std::vector<std::uint32_t> labels = data::read_semantickitti_labels(labels_file, static_cast<std::int64_t>(cloud.size()));
  std::map<std::uint16_t, int> cluster_of_instance;
  std::vector<test_util::ScenePoint> points;
  std::vector<std::array<double, 6>> extent;  // min x, y, z, max x, y, z per cluster
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (std::abs(cloud.x[i]) > crop || std::abs(cloud.y[i]) > crop) continue;
    const std::uint16_t instance = data::instance_of(labels[i]);
    int cluster = -1;
    if (instance != 0) {
      auto [it, added] = cluster_of_instance.emplace(instance, static_cast<int>(extent.size()));
      if (added) extent.push_back({1e9, 1e9, 1e9, -1e9, -1e9, -1e9});
      cluster = it->second;
      auto& e = extent[static_cast<std::size_t>(cluster)];
      const double xyz[3] = {cloud.x[i], cloud.y[i], cloud.z[i]};
      for (int a = 0; a < 3; ++a) {
        e[static_cast<std::size_t>(a)] = std::min(e[static_cast<std::size_t>(a)], xyz[a]);
        e[static_cast<std::size_t>(a + 3)] = std::max(e[static_cast<std::size_t>(a + 3)], xyz[a]);
      }
    }
    points.push_back({cloud.x[i], cloud.y[i], cloud.z[i], cloud.intensity[i], cluster});
  }
  std::vector<test_util::SceneBox> boxes;
  for (const auto& e : extent) boxes.push_back({(e[0] + e[3]) / 2, (e[1] + e[4]) / 2, (e[2] + e[5]) / 2, e[3] - e[0], e[4] - e[1], e[5] - e[2], 0.0});
  PretrainBatch batch;
  std::mt19937_64 rng(3);
  test_util::add_scene(batch, points, boxes, 0.5, rng, "semkitti/00/000000");
  return batch;
}

TEST(PretrainModel, RealFrameInstancesAsSegments) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  PSA_REQUIRE_REAL_FRAME(labels_file, "semkitti_00_000000.label");
  const PretrainBatch batch = real_frame_batch(bin, labels_file, 6.0f);
  ASSERT_GT(batch.segment_count, 0) << "no labelled instances within 6 m";
  at::manual_seed(21);
  PretrainModel model(tiny(PretrainModelConfig::psa_sc()));
  model->train();
  const PretrainStepOutput out = model->forward(batch);
  EXPECT_EQ(out.segments, batch.segment_count);
  EXPECT_GT(out.query_voxels, 1000);
  EXPECT_TRUE(std::isfinite(out.loss.item<double>()));
  EXPECT_GT(out.loss_box, 0.0);
  out.loss.backward();
  EXPECT_GT(model->backbone()->named_parameters()["stem1.conv.weight"].grad().abs().sum().item<double>(), 0.0);
  std::cout << "real frame: " << out.query_voxels << " query voxels, " << out.segments << " segments, " << out.foreground_voxels
            << " foreground voxels, contrastive " << out.loss_contrastive << ", box " << out.loss_box << "\n";
}

// Timing of one full step with the reference network (21.7 M parameters) on the real crop; a measurement, not
// a check, so disabled by default: run with --gtest_also_run_disabled_tests --gtest_filter='*StepTime*'.
TEST(PretrainModel, DISABLED_ReferenceNetworkStepTime) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  PSA_REQUIRE_REAL_FRAME(labels_file, "semkitti_00_000000.label");
  const PretrainBatch batch = real_frame_batch(bin, labels_file, 12.0f);
  at::manual_seed(25);
  PretrainModel model(PretrainModelConfig::psa_sc());
  model->train();
  torch::optim::SGD sgd(model->trainable_parameters(), torch::optim::SGDOptions(0.12).momentum(0.9).nesterov(true).weight_decay(1e-4));
  for (int step = 0; step < 3; ++step) {
    const auto start = std::chrono::steady_clock::now();
    const PretrainStepOutput out = model->forward(batch);
    const auto forward_done = std::chrono::steady_clock::now();
    sgd.zero_grad();
    out.loss.backward();
    sgd.step();
    model->after_step(out);
    const auto done = std::chrono::steady_clock::now();
    std::cout << "step " << step << ": " << out.query_voxels << " + " << out.key_voxels << " voxels, forward "
              << std::chrono::duration<double, std::milli>(forward_done - start).count() << " ms, backward + step + after_step "
              << std::chrono::duration<double, std::milli>(done - forward_done).count() << " ms, loss " << out.loss_total << "\n";
  }
}

}  // namespace
}  // namespace psa::trainer
