#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <limits>
#include <set>

#include "psa/common/error.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/seg/linear_probe.hpp"
#include "psa/trainer/seg/seg_data.hpp"

namespace seg = psa::trainer::seg;

namespace {

// Rows of `classes - 1` well separated Gaussian blobs in 6 dimensions (class c > 0 centred at 4 e_(c-1)) plus
// ignore-labelled rows (label 0) placed on class 1's blob: they must neither be learned nor predicted.
struct Blobs {
  at::Tensor x, y;
};
Blobs blobs(int classes, int per_class, std::uint64_t seed, int ignored = 0) {
  at::manual_seed(seed);
  std::vector<at::Tensor> xs, ys;
  for (int c = 1; c < classes; ++c) {
    at::Tensor centre = at::zeros({6});
    centre[c - 1] = 4.0;
    xs.push_back(centre + 0.5 * at::randn({per_class, 6}));
    ys.push_back(at::full({per_class}, c, at::kLong));
  }
  if (ignored > 0) {
    at::Tensor centre = at::zeros({6});
    centre[0] = 4.0;
    xs.push_back(centre + 0.5 * at::randn({ignored, 6}));
    ys.push_back(at::zeros({ignored}, at::kLong));
  }
  return {at::cat(xs), at::cat(ys)};
}

seg::LinearProbeParams quick() {
  seg::LinearProbeParams p;
  p.epochs = 30;
  p.batch_size = 64;
  p.lr = 0.05;
  return p;
}

psa::data::Frame ring_frame(int n) {
  psa::data::Frame f;
  f.id = "00/000003";
  std::vector<std::uint16_t> raw;
  for (int i = 0; i < n; ++i) {
    const double a = 0.05 * i;
    f.cloud.push_back(static_cast<float>(8 * std::cos(a)), static_cast<float>(8 * std::sin(a)), static_cast<float>(-1.5 + 0.01 * (i % 40)),
                      0.3f);
    raw.push_back(i % 3 == 0 ? 10 : 40);
  }
  f.labels = psa::data::PointLabels::from_semantic(raw);
  return f;
}

}  // namespace

TEST(LinearProbe, SeparatesLinearlySeparableClassesAndGeneralises) {
  const Blobs train = blobs(4, 200, 1);
  seg::LinearProbeReport report;
  const seg::LinearProbe probe = seg::train_linear_probe(train.x, train.y, 4, 0, quick(), &report);
  EXPECT_EQ(report.voxels, 600);
  EXPECT_EQ(report.epoch_loss.size(), 30u);
  EXPECT_LT(report.epoch_loss.back(), 0.1 * report.epoch_loss.front());
  EXPECT_GT(report.train_accuracy, 0.99);
  const Blobs test = blobs(4, 100, 2);
  const double accuracy = probe.predict(test.x).eq(test.y).to(at::kDouble).mean().item<double>();
  EXPECT_GT(accuracy, 0.99);
  EXPECT_EQ(probe.weight.sizes(), (std::vector<std::int64_t>{4, 6}));
}

TEST(LinearProbe, IgnoreRowsAreDroppedAndTheIgnoreClassNeverPredicted) {
  const Blobs train = blobs(3, 100, 3, /*ignored=*/300);
  seg::LinearProbeReport report;
  const seg::LinearProbe probe = seg::train_linear_probe(train.x, train.y, 3, 0, quick(), &report);
  EXPECT_EQ(report.voxels, 200);
  const at::Tensor predicted = probe.predict(train.x);
  EXPECT_EQ(predicted.eq(0).sum().item<std::int64_t>(), 0);
  // The ignored rows sit on class 1's blob, so that is what they are called.
  EXPECT_TRUE(predicted.slice(0, 200).eq(1).all().item<bool>());
  EXPECT_TRUE(std::isinf(probe.logits(train.x.slice(0, 0, 1))[0][0].item<float>()));
}

TEST(LinearProbe, SameSeedSameWeightsOtherSeedOtherOrder) {
  const Blobs train = blobs(3, 150, 4);
  seg::LinearProbeParams p = quick();
  p.epochs = 3;
  const seg::LinearProbe a = seg::train_linear_probe(train.x, train.y, 3, 0, p);
  const seg::LinearProbe b = seg::train_linear_probe(train.x, train.y, 3, 0, p);
  EXPECT_TRUE(at::equal(a.weight, b.weight));
  EXPECT_TRUE(at::equal(a.bias, b.bias));
  p.seed = 9;
  const seg::LinearProbe c = seg::train_linear_probe(train.x, train.y, 3, 0, p);
  EXPECT_FALSE(at::equal(a.weight, c.weight));
}

TEST(LinearProbe, StandardisesFeaturesAndToleratesConstantChannels) {
  Blobs train = blobs(3, 100, 5);
  train.x = at::cat({train.x * 1000 + 50, at::full({train.x.size(0), 1}, 7.0)}, 1);  // badly scaled plus a dead channel
  seg::LinearProbeReport report;
  const seg::LinearProbe probe = seg::train_linear_probe(train.x, train.y, 3, 0, quick(), &report);
  EXPECT_GT(report.train_accuracy, 0.99);
  EXPECT_FLOAT_EQ(probe.inv_std[6].item<float>(), 1.0f);
  EXPECT_TRUE(at::isfinite(probe.weight).all().item<bool>());
}

TEST(LinearProbe, ClassBalancingRaisesTheRareClassRecall) {
  // Class 2 overlaps class 1 and is 20x rarer: unweighted CE gives it up, 1/sqrt(frequency) weighting does not.
  at::manual_seed(6);
  const at::Tensor x = at::cat({at::randn({2000, 2}), at::randn({100, 2}) + 1.0});
  const at::Tensor y = at::cat({at::full({2000}, 1, at::kLong), at::full({100}, 2, at::kLong)});
  seg::LinearProbeParams p = quick();
  const auto recall = [&](const seg::LinearProbe& probe) {
    return probe.predict(x.slice(0, 2000)).eq(2).to(at::kDouble).mean().item<double>();
  };
  const double plain = recall(seg::train_linear_probe(x, y, 3, 0, p));
  p.class_balanced = true;
  const double balanced = recall(seg::train_linear_probe(x, y, 3, 0, p));
  EXPECT_GT(balanced, plain + 0.05) << "plain " << plain << ", balanced " << balanced;
}

TEST(LinearProbe, BadInputsAreRejectedWithTheNumbers) {
  const Blobs train = blobs(3, 20, 7);
  try {
    seg::train_linear_probe(train.x, train.y.slice(0, 1), 3, 0, quick());
    FAIL() << "size mismatch accepted";
  } catch (const psa::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("39 entries, features have 40 rows"), std::string::npos) << e.what();
  }
  at::Tensor nan_x = train.x.clone();
  nan_x[3][2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(seg::train_linear_probe(nan_x, train.y, 3, 0, quick()), psa::UsageError);
  at::Tensor inf_x = train.x.clone();
  inf_x[0][0] = std::numeric_limits<float>::infinity();
  EXPECT_THROW(seg::train_linear_probe(inf_x, train.y, 3, 0, quick()), psa::UsageError);
  EXPECT_THROW(seg::train_linear_probe(train.x, train.y + 5, 3, 0, quick()), psa::UsageError);
  EXPECT_THROW(seg::train_linear_probe(train.x, train.y - 5, 3, 0, quick()), psa::UsageError);
  EXPECT_THROW(seg::train_linear_probe(train.x, at::zeros_like(train.y), 3, 0, quick()), psa::UsageError);  // all ignored
  EXPECT_THROW(seg::train_linear_probe(at::zeros({0, 6}), at::zeros({0}, at::kLong), 3, 0, quick()), psa::UsageError);  // empty
  EXPECT_THROW(seg::train_linear_probe(train.x, train.y, 1, 0, quick()), psa::UsageError);
  EXPECT_THROW(seg::train_linear_probe(train.x.flatten(), train.y, 3, 0, quick()), psa::UsageError);
  const auto bad = [&](auto change) {
    seg::LinearProbeParams p = quick();
    change(p);
    EXPECT_THROW(p.validate(), psa::UsageError);
    EXPECT_THROW(seg::train_linear_probe(train.x, train.y, 3, 0, p), psa::UsageError);
  };
  bad([](seg::LinearProbeParams& p) { p.epochs = 0; });
  bad([](seg::LinearProbeParams& p) { p.batch_size = 0; });
  bad([](seg::LinearProbeParams& p) { p.lr = 0; });
  bad([](seg::LinearProbeParams& p) { p.lr = std::numeric_limits<double>::quiet_NaN(); });
  bad([](seg::LinearProbeParams& p) { p.weight_decay = -1; });
  bad([](seg::LinearProbeParams& p) { p.max_voxels_per_frame = -1; });
}

TEST(LinearProbe, SampleRowsIsAUniformSubsetInOrder) {
  const std::vector<std::int64_t> all = seg::sample_rows(5, 0, 1);
  EXPECT_EQ(all, (std::vector<std::int64_t>{0, 1, 2, 3, 4}));
  EXPECT_EQ(seg::sample_rows(5, 9, 1), all);
  EXPECT_TRUE(seg::sample_rows(0, 3, 1).empty());
  const std::vector<std::int64_t> some = seg::sample_rows(1000, 100, 2);
  ASSERT_EQ(some.size(), 100u);
  EXPECT_TRUE(std::is_sorted(some.begin(), some.end()));
  EXPECT_EQ(std::set<std::int64_t>(some.begin(), some.end()).size(), 100u);
  EXPECT_GE(some.front(), 0);
  EXPECT_LT(some.back(), 1000);
  EXPECT_EQ(seg::sample_rows(1000, 100, 2), some);
  EXPECT_NE(seg::sample_rows(1000, 100, 3), some);
  // Uniform: the mean index of many draws is near the middle.
  double mean = 0;
  for (std::int64_t r : seg::sample_rows(100000, 5000, 4)) mean += static_cast<double>(r) / 5000;
  EXPECT_NEAR(mean, 50000, 2500);
}

TEST(LinearProbe, NormModesParseAndPrint) {
  EXPECT_EQ(seg::parse_probe_norm("frame"), seg::ProbeNorm::frame);
  EXPECT_EQ(seg::parse_probe_norm("stored"), seg::ProbeNorm::stored);
  EXPECT_EQ(seg::to_string(seg::ProbeNorm::stored), "stored");
  EXPECT_THROW(seg::parse_probe_norm("batch"), psa::UsageError);
}

TEST(LinearProbe, BackboneFeaturesLeaveTheBackboneAsTheyFoundIt) {
  at::manual_seed(0);
  psa::trainer::MinkUNet backbone(psa::trainer::minkunet_variant("tiny"));
  backbone->eval();
  const seg::SegSample sample = seg::make_eval_sample(ring_frame(300), psa::data::learning_map("semantickitti"), seg::SegDataParams{});
  std::vector<at::Tensor> before;
  for (const at::Tensor& b : backbone->buffers()) before.push_back(b.clone());

  const at::Tensor framed = seg::backbone_features(*backbone, sample, c10::Device(c10::kCPU), seg::ProbeNorm::frame);
  EXPECT_EQ(framed.size(0), sample.voxels.voxels());
  EXPECT_EQ(framed.size(1), backbone->output_channels());
  EXPECT_FALSE(backbone->is_training());
  const std::vector<at::Tensor> after = backbone->buffers();
  for (std::size_t i = 0; i < before.size(); ++i) EXPECT_TRUE(at::equal(before[i], after[i])) << "buffer " << i << " moved";

  // Stored statistics are the eval-mode network; at initialisation (mean 0, var 1) that differs from frame norm.
  const at::Tensor stored = seg::backbone_features(*backbone, sample, c10::Device(c10::kCPU), seg::ProbeNorm::stored);
  EXPECT_EQ(stored.sizes(), framed.sizes());
  EXPECT_FALSE(at::allclose(stored, framed));
  backbone->train();
  seg::backbone_features(*backbone, sample, c10::Device(c10::kCPU), seg::ProbeNorm::stored);
  EXPECT_TRUE(backbone->is_training());

  seg::SegSample empty;
  empty.frame_id = "00/000000";
  EXPECT_EQ(seg::backbone_features(*backbone, empty, c10::Device(c10::kCPU), seg::ProbeNorm::frame).size(0), 0);
}

TEST(LinearProbe, PointPredictionsFollowTheVoxelsAndCheckSizes) {
  psa::data::Frame frame = ring_frame(60);
  frame.cloud.x[5] = std::numeric_limits<float>::quiet_NaN();
  const seg::SegSample sample = seg::make_eval_sample(frame, psa::data::learning_map("semantickitti"), seg::SegDataParams{});
  const std::int64_t voxels = sample.voxels.voxels();
  // A probe on 2 channels that predicts class 1 for channel 0 and class 2 for channel 1.
  seg::LinearProbe probe;
  probe.mean = at::zeros({2});
  probe.inv_std = at::ones({2});
  probe.weight = at::zeros({3, 2});
  probe.weight[1][0] = 1;
  probe.weight[2][1] = 1;
  probe.bias = at::zeros({3});
  at::Tensor features = at::zeros({voxels, 2});
  for (std::int64_t v = 0; v < voxels; ++v) features[v][v % 2] = 1;
  const std::vector<std::uint16_t> points = seg::probe_predict_points(probe, features, sample);
  ASSERT_EQ(points.size(), 60u);
  EXPECT_EQ(points[5], 0) << "the NaN point has no voxel and gets the ignore id";
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::int64_t v = sample.voxels.point_to_voxel[i];
    if (v >= 0) {
      EXPECT_EQ(points[i], v % 2 == 0 ? 1 : 2) << "point " << i;
    }
  }
  EXPECT_THROW(seg::probe_predict_points(probe, features.slice(0, 1), sample), psa::Error);
}
