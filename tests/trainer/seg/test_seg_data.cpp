#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <limits>
#include <cstring>
#include <set>

#include "psa/common/error.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/seg/predict.hpp"
#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "test_support.hpp"

namespace seg = psa::trainer::seg;

namespace {

const psa::data::LearningMap& kitti() { return psa::data::learning_map("semantickitti"); }

// n points on a line x = 0.3 i, raw labels cycling through car (10), road (40), unlabeled (0), vegetation (70).
psa::data::Frame line_frame(int n) {
  psa::data::Frame f;
  f.id = "00/000007";
  std::vector<std::uint16_t> raw;
  const std::uint16_t cycle[] = {10, 40, 0, 70};
  for (int i = 0; i < n; ++i) {
    f.cloud.push_back(0.3f * static_cast<float>(i) + 1.0f, 0.5f, -1.0f, 0.25f);
    raw.push_back(cycle[i % 4]);
  }
  f.labels = psa::data::PointLabels::from_semantic(raw);
  return f;
}

seg::SegDataParams no_augment() {
  seg::SegDataParams p;
  p.augment.enabled = false;
  return p;
}

}  // namespace

TEST(SegData, TrainingLabelsMapThroughTheLearningMap) {
  const auto ids = seg::training_labels(line_frame(4), kitti());
  EXPECT_EQ(ids, (std::vector<std::uint16_t>{1, 9, 0, 15}));
  psa::data::Frame unlabeled = line_frame(3);
  unlabeled.labels.reset();
  EXPECT_THROW(seg::training_labels(unlabeled, kitti()), psa::Error);
  psa::data::Frame short_labels = line_frame(3);
  short_labels.labels->semantic.pop_back();
  try {
    seg::training_labels(short_labels, kitti());
    FAIL() << "label count mismatch accepted";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("labels has 2 entries, cloud has 3 points"), std::string::npos) << e.what();
  }
}

TEST(SegData, TrainingSampleCapsPointsAndLabelsVoxels) {
  seg::SegDataParams params = no_augment();
  params.max_points = 25;
  const psa::data::Frame frame = line_frame(100);
  const seg::SegSample s = seg::make_training_sample(frame, kitti(), params, 11);
  ASSERT_EQ(s.source_point.size(), 25u);
  EXPECT_TRUE(std::is_sorted(s.source_point.begin(), s.source_point.end()));
  EXPECT_EQ(std::set<std::uint32_t>(s.source_point.begin(), s.source_point.end()).size(), 25u);
  const auto all = seg::training_labels(frame, kitti());
  for (std::size_t i = 0; i < s.source_point.size(); ++i) EXPECT_EQ(s.point_label[i], all[s.source_point[i]]);
  // 0.3 m apart on a 0.1 m grid: one voxel per point, each carrying its point's label and raw xyz.
  ASSERT_EQ(s.voxels.voxels(), 25);
  for (std::int64_t v = 0; v < s.voxels.voxels(); ++v) {
    const auto rep = static_cast<std::size_t>(s.voxels.representative[static_cast<std::size_t>(v)]);
    EXPECT_EQ(s.voxel_label[static_cast<std::size_t>(v)], s.point_label[rep]);
    EXPECT_FLOAT_EQ(s.voxels.features[static_cast<std::size_t>(v) * 4], frame.cloud.x[s.source_point[rep]]);
  }
  // Same seed, same sample; another seed, another subset.
  EXPECT_EQ(seg::make_training_sample(frame, kitti(), params, 11).source_point, s.source_point);
  EXPECT_NE(seg::make_training_sample(frame, kitti(), params, 12).source_point, s.source_point);
}

// Flips and rotations keep the distance from the z axis; scaling multiplies it by the same factor for every point.
TEST(SegData, AugmentationIsARigidFlipRotationAndScale) {
  seg::SegDataParams params;
  params.max_points = 0;
  const psa::data::Frame frame = line_frame(40);
  bool any_moved = false;
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    const seg::SegSample s = seg::make_training_sample(frame, kitti(), params, seed);
    ASSERT_EQ(s.source_point.size(), 40u);
    double factor = -1;
    for (std::int64_t v = 0; v < s.voxels.voxels(); ++v) {
      const float* f = &s.voxels.features[static_cast<std::size_t>(v) * 4];
      const std::size_t src = s.source_point[static_cast<std::size_t>(s.voxels.representative[static_cast<std::size_t>(v)])];
      const double r0 = std::hypot(frame.cloud.x[src], frame.cloud.y[src]), r = std::hypot(f[0], f[1]);
      const double k = r / r0;
      if (factor < 0) factor = k;
      EXPECT_NEAR(k, factor, 1e-4);
      EXPECT_NEAR(f[2], frame.cloud.z[src] * factor, 1e-4);
      EXPECT_FLOAT_EQ(f[3], frame.cloud.intensity[src]);
      if (std::abs(f[0] - frame.cloud.x[src]) > 1e-3) any_moved = true;
    }
    EXPECT_GE(factor, 0.95 - 1e-6);
    EXPECT_LE(factor, 1.05 + 1e-6);
  }
  EXPECT_TRUE(any_moved);
  params.augment.scale_min = 2;
  params.augment.scale_max = 1;
  EXPECT_THROW(seg::make_training_sample(frame, kitti(), params, 0), psa::UsageError);
}

TEST(SegData, NonFinitePoints) {
  psa::data::Frame frame = line_frame(6);
  frame.cloud.x[1] = std::numeric_limits<float>::quiet_NaN();
  frame.cloud.z[4] = std::numeric_limits<float>::infinity();
  const seg::SegSample train = seg::make_training_sample(frame, kitti(), no_augment(), 0);
  EXPECT_EQ(train.source_point, (std::vector<std::uint32_t>{0, 2, 3, 5}));
  const seg::SegSample eval = seg::make_eval_sample(frame, kitti(), no_augment());
  ASSERT_EQ(eval.point_label.size(), 6u);
  EXPECT_EQ(eval.voxels.point_to_voxel[1], -1);
  EXPECT_EQ(eval.voxels.point_to_voxel[4], -1);
  EXPECT_GE(eval.voxels.point_to_voxel[0], 0);
  // Every point non-finite: nothing to train on, but evaluation still covers every point.
  psa::data::Frame bad = line_frame(2);
  bad.cloud.x = {std::nanf(""), std::nanf("")};
  EXPECT_THROW(seg::make_training_sample(bad, kitti(), no_augment(), 0), psa::Error);
  EXPECT_EQ(seg::make_eval_sample(bad, kitti(), no_augment()).voxels.voxels(), 0);
}

TEST(SegData, InverseLearningMapMatchesSemanticKittiApi) {
  const auto inv = seg::inverse_learning_map(kitti());
  ASSERT_EQ(inv.size(), 20u);
  EXPECT_EQ(inv[0], 0u);
  EXPECT_EQ(inv[1], 10u);
  EXPECT_EQ(inv[5], 20u);  // other-vehicle, not bus (13)
  EXPECT_EQ(inv[9], 40u);
  EXPECT_EQ(inv[19], 81u);
  for (const char* name : {"semantickitti", "nuscenes", "waymo"}) {
    const auto& map = psa::data::learning_map(name);
    const auto inverse = seg::inverse_learning_map(map);
    for (int t = 0; t < map.num_classes(); ++t) EXPECT_EQ(map.map(inverse[static_cast<std::size_t>(t)]), t) << name << " class " << t;
  }
}

TEST(Predict, LabelBytesAndPredictions) {
  const auto inv = seg::inverse_learning_map(kitti());
  const std::string bytes = seg::prediction_label_bytes({1, 9, 0}, inv);
  ASSERT_EQ(bytes.size(), 12u);
  std::uint32_t v[3];
  std::memcpy(v, bytes.data(), 12);
  EXPECT_EQ(v[0], 10u);
  EXPECT_EQ(v[1], 40u);
  EXPECT_EQ(v[2], 0u);
  EXPECT_THROW(seg::prediction_label_bytes({20}, inv), psa::Error);

  // The model never predicts the ignore class; points without a voxel get it.
  seg::SegModelConfig config;
  config.backbone = psa::trainer::MinkUNetConfig::tiny();
  seg::SegModel model(config);
  {
    at::NoGradGuard no_grad;
    model->head_bias()[0].fill_(1e6);  // class 0 would win everywhere if it were not masked
  }
  model->eval();
  psa::data::Frame frame = line_frame(12);
  frame.cloud.y[3] = std::numeric_limits<float>::quiet_NaN();
  const seg::SegSample sample = seg::make_eval_sample(frame, kitti(), no_augment());
  const auto predicted = seg::predict_points(*model, sample, c10::Device(c10::kCPU), 0);
  ASSERT_EQ(predicted.size(), 12u);
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    if (i == 3)
      EXPECT_EQ(predicted[i], 0);
    else
      EXPECT_NE(predicted[i], 0) << i;
  }
}

TEST(SegData, RealSemanticKittiFrame) {
  PSA_REQUIRE_REAL_FRAME(points, "semkitti_00_000000.bin");
  PSA_REQUIRE_REAL_FRAME(labels, "semkitti_00_000000.label");
  psa::data::FrameRef ref;
  ref.id = "00/000000";
  ref.points = points;
  ref.labels = labels;
  const psa::data::Frame frame = psa::data::read_frame(ref);
  const seg::SegSample eval = seg::make_eval_sample(frame, kitti(), {});
  EXPECT_EQ(eval.point_label.size(), 124668u);
  const seg::SegSample train = seg::make_training_sample(frame, kitti(), {}, 3);
  EXPECT_EQ(train.source_point.size(), 80000u);
  EXPECT_LT(train.voxels.voxels(), 80000);
  EXPECT_GT(train.voxels.voxels(), 20000);
  // Road (9) and car (1) are in this frame, and labels survive sampling.
  std::set<std::int64_t> classes(train.voxel_label.begin(), train.voxel_label.end());
  EXPECT_TRUE(classes.count(9));
  EXPECT_TRUE(classes.count(1));
}
