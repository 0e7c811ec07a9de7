// The CenterPoint-style head's blocks: grid, Gaussian radius against a hand computation, heat-map and regression
// targets, the focal and L1 losses against hand values, and decoding that recovers the boxes from ideal maps.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "psa/common/error.hpp"
#include "psa/trainer/det/center_head.hpp"

namespace psa::trainer::det {
namespace {

Box3D box(double x, double y, double z, double l, double w, double h, double yaw) {
  Box3D b;
  b.cx = x, b.cy = y, b.cz = z, b.l = l, b.w = w, b.h = h, b.yaw = yaw;
  return b;
}

// 20 x 20 m at 0.5 m: 40 x 40 cells.
BevGrid small_grid() {
  BevGrid g;
  g.x_max = 20;
  g.y_min = -10;
  g.y_max = 10;
  g.cell = 0.5;
  return g;
}

TEST(CenterHead, GridAndRadius) {
  const BevGrid g;
  EXPECT_EQ(g.rows(), 176);
  EXPECT_EQ(g.cols(), 200);
  BevGrid bad;
  bad.cell = 0;
  EXPECT_THROW(bad.validate(), UsageError);
  bad = {};
  bad.x_max = -1;
  EXPECT_THROW(bad.validate(), UsageError);
  // A 4 x 4-cell box at overlap 0.1, by hand: the three cases give 5.706, 10.53 and 1.730; the smallest wins.
  EXPECT_NEAR(gaussian_radius(4, 4, 0.1), (-1.6 + std::sqrt(25.6)) / 2, 1e-12);
  EXPECT_GT(gaussian_radius(10, 4, 0.1), gaussian_radius(4, 4, 0.1));  // grows with the box
  EXPECT_LT(gaussian_radius(10, 4, 0.7), gaussian_radius(10, 4, 0.1));  // a stricter overlap allows less shift
  EXPECT_THROW(gaussian_radius(4, 4, 0), UsageError);
}

TEST(CenterHead, TargetsPeakAtTheCentres) {
  const BevGrid g = small_grid();
  const std::vector<GtObject> objects = {{box(5.3, 2.1, -0.9, 4.0, 1.8, 1.5, 0.4), 0}, {box(12.0, -4.6, -1.0, 0.8, 0.6, 1.7, -2.0), 1},
                                         {box(30.0, 0.0, -1.0, 4.0, 1.8, 1.5, 0.0), 0},  // outside the grid
                                         {box(8.0, 0.0, -1.0, 4.0, 1.8, 1.5, 0.0), 5}};  // class out of range
  const CenterTargets t = make_center_targets(objects, 2, g);
  ASSERT_EQ(t.heatmap.sizes(), (std::vector<std::int64_t>{2, 40, 40}));
  ASSERT_EQ(t.index.size(0), 2);
  // Object 0: centre cell (10, 24) (5.3 / 0.5 = 10.6, (2.1 + 10) / 0.5 = 24.2), offset (0.6, 0.2).
  EXPECT_EQ(t.index[0].item<std::int64_t>(), 10 * 40 + 24);
  EXPECT_EQ(t.heatmap[0][10][24].item<float>(), 1.0F);
  EXPECT_LT(t.heatmap[0][10][26].item<float>(), 1.0F);
  EXPECT_GT(t.heatmap[0][10][26].item<float>(), 0.0F);
  EXPECT_EQ(t.heatmap[1][10][24].item<float>(), 0.0F);  // the other class's plane
  EXPECT_NEAR(t.regression[0][0].item<float>(), 0.6, 1e-5);
  EXPECT_NEAR(t.regression[0][1].item<float>(), 0.2, 1e-5);
  EXPECT_NEAR(t.regression[0][2].item<float>(), -0.9, 1e-6);
  EXPECT_NEAR(t.regression[0][3].item<float>(), std::log(4.0), 1e-6);
  EXPECT_NEAR(t.regression[0][6].item<float>(), std::sin(0.4), 1e-6);
  EXPECT_NEAR(t.regression[0][7].item<float>(), std::cos(0.4), 1e-6);
  EXPECT_EQ(t.cls[1].item<std::int64_t>(), 1);
  EXPECT_EQ(at::eq(t.heatmap, 1.0).sum().item<std::int64_t>(), 2);  // exactly one 1 per object
  // Empty, and bad objects.
  EXPECT_EQ(make_center_targets({}, 3, g).heatmap.sum().item<float>(), 0.0F);
  EXPECT_THROW(make_center_targets({{box(5, 0, -1, 0, 1, 1, 0), 0}}, 2, g), Error);
  EXPECT_THROW(make_center_targets({{box(NAN, 0, -1, 1, 1, 1, 0), 0}}, 2, g), Error);
  EXPECT_THROW(make_center_targets({}, 0, g), UsageError);
}

TEST(CenterHead, LossesAgainstHandValues) {
  // One centre (target 1) with logit 0 (p = 1/2): (1/2)^2 * log 2. One background cell, target 0.5, logit 0:
  // (1 - 0.5)^4 * (1/2)^2 * log 2. Divided by one centre.
  at::Tensor logits = at::zeros({1, 1, 1, 2}).requires_grad_(true);
  const at::Tensor target = at::tensor({1.0F, 0.5F}).reshape({1, 1, 1, 2});
  const at::Tensor loss = center_focal_loss(logits, target);
  const double log2 = std::log(2.0);
  EXPECT_NEAR(loss.item<double>(), 0.25 * log2 + 0.0625 * 0.25 * log2, 1e-6);
  loss.backward();
  EXPECT_LT(logits.grad()[0][0][0][0].item<float>(), 0.0F);  // push the centre up
  EXPECT_GT(logits.grad()[0][0][0][1].item<float>(), 0.0F);  // and the background down
  // Saturated logits stay finite.
  EXPECT_TRUE(std::isfinite(center_focal_loss(at::full({1, 1, 1, 2}, -100.0), target).item<double>()));
  EXPECT_THROW(center_focal_loss(at::zeros({1, 1, 2}), target), Error);

  // L1 at the centre cells: prediction zero everywhere except channel 0 of cell 3 (= 0.5); targets all 1.
  at::Tensor prediction = at::zeros({kCenterRegression, 2, 2});
  prediction[0][1][1] = 0.5;
  const at::Tensor index = at::tensor({3, 0}, at::kLong);
  const at::Tensor reg_target = at::ones({2, kCenterRegression});
  EXPECT_NEAR(center_regression_loss(prediction, index, reg_target).item<double>(), (0.5 + 7 + 8) / 2.0, 1e-6);
  EXPECT_EQ(center_regression_loss(prediction, at::zeros({0}, at::kLong), at::zeros({0, kCenterRegression})).item<double>(), 0.0);
  EXPECT_THROW(center_regression_loss(at::zeros({3, 2, 2}), index, reg_target), Error);
  EXPECT_THROW(center_regression_loss(prediction, index, at::ones({2, 3})), Error);
}

// regression_radius r: every cell within Chebyshev distance r of a centre learns the box, with its own offset, and
// weights that follow the heat map's Gaussian and sum to 1 per object; cells off the grid are left out.
TEST(CenterHead, RegressionAroundTheCentres) {
  const BevGrid g = small_grid();
  CenterTargetParams params;
  params.regression_radius = 1;
  const std::vector<GtObject> objects = {{box(5.3, 2.1, -0.9, 4.0, 1.8, 1.5, 0.4), 0}, {box(0.2, -4.6, -1.0, 0.8, 0.6, 1.7, -2.0), 1}};
  const CenterTargets t = make_center_targets(objects, 2, g, params);
  EXPECT_EQ(t.objects, 2);
  ASSERT_EQ(t.index.size(0), 9 + 6);  // the second centre lies in row 0: its row -1 is off the grid
  ASSERT_EQ(t.weight.size(0), 15);
  EXPECT_NEAR(t.weight.slice(0, 0, 9).sum().item<double>(), 1.0, 1e-6);
  EXPECT_NEAR(t.weight.slice(0, 9, 15).sum().item<double>(), 1.0, 1e-6);
  // Centre (10, 24), radius max(2, CornerNet's) cells, so sigma = (2 r + 1) / 6; the centre's weight is the largest.
  const double r = std::max(2.0, std::floor(gaussian_radius(4.0 / 0.5, 1.8 / 0.5, 0.1)));
  const double sigma = (2 * r + 1) / 6, side = std::exp(-1 / (2 * sigma * sigma)), corner = side * side;
  const double total = 1 + 4 * side + 4 * corner;
  for (std::int64_t k = 0; k < 9; ++k) {
    const std::int64_t cell = t.index[k].item<std::int64_t>(), row = cell / 40, col = cell % 40;
    const int ring = static_cast<int>(std::abs(row - 10) + std::abs(col - 24));
    EXPECT_NEAR(t.weight[k].item<double>(), (ring == 0 ? 1.0 : ring == 1 ? side : corner) / total, 1e-6) << k;
    // The offset is seen from this cell: cell + offset is the centre.
    EXPECT_NEAR(static_cast<double>(row) + t.regression[k][0].item<double>(), 10.6, 1e-5);
    EXPECT_NEAR(static_cast<double>(col) + t.regression[k][1].item<double>(), 24.2, 1e-5);
    EXPECT_NEAR(t.regression[k][2].item<double>(), -0.9, 1e-6);  // the rest is the box's
    EXPECT_EQ(t.cls[k].item<std::int64_t>(), 0);
  }
  // Radius 0 is the centre alone with weight 1.
  const CenterTargets centre = make_center_targets(objects, 2, g);
  EXPECT_EQ(centre.index.size(0), 2);
  EXPECT_TRUE(at::equal(centre.weight, at::ones({2})));
  params.regression_radius = -1;
  EXPECT_THROW(make_center_targets(objects, 2, g, params), UsageError);

  // The weighted sum against hand values: per-cell L1 (sum over channels) times weight.
  at::Tensor prediction = at::zeros({kCenterRegression, 2, 2});
  prediction[0][1][1] = 0.5;
  const at::Tensor index = at::tensor({3, 0}, at::kLong);
  const at::Tensor target = at::ones({2, kCenterRegression});
  EXPECT_NEAR(center_regression_loss_sum(prediction, index, target, at::tensor({0.25F, 0.75F})).item<double>(), 0.25 * 7.5 + 0.75 * 8, 1e-6);
  EXPECT_EQ(center_regression_loss_sum(prediction, at::zeros({0}, at::kLong), at::zeros({0, kCenterRegression}), at::zeros({0})).item<double>(), 0.0);
  EXPECT_THROW(center_regression_loss_sum(prediction, index, target, at::ones({3})), Error);
}

TEST(CenterHead, DecodingRecoversBoxesFromIdealMaps) {
  const BevGrid g;  // the KITTI grid
  const std::vector<GtObject> objects = {{box(10.3, 2.1, -0.9, 4.0, 1.8, 1.5, 0.4), 0}, {box(25.7, -6.2, -1.1, 0.7, 0.6, 1.7, -2.5), 1},
                                         {box(40.1, 12.9, -0.7, 1.8, 0.6, 1.7, 3.0), 2}};
  const CenterTargets t = make_center_targets(objects, 3, g);
  // Ideal logits: large at the centres, very negative elsewhere; regression written at the centre cells.
  at::Tensor logits = at::full({3, g.rows(), g.cols()}, -20.0);
  at::Tensor regression = at::zeros({kCenterRegression, g.rows(), g.cols()});
  for (std::int64_t k = 0; k < t.index.size(0); ++k) {
    const std::int64_t cell = t.index[k].item<std::int64_t>(), c = t.cls[k].item<std::int64_t>();
    logits[c][cell / g.cols()][cell % g.cols()] = 5.0 - static_cast<double>(k);  // distinct scores
    for (int ch = 0; ch < kCenterRegression; ++ch) regression[ch][cell / g.cols()][cell % g.cols()] = t.regression[k][ch];
  }
  const auto found = decode_centers(logits, regression, g, 10, 0.5);
  ASSERT_EQ(found.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const Box3D& a = found[k].box;
    const Box3D& b = objects[k].box;
    EXPECT_EQ(found[k].cls, objects[k].cls);
    EXPECT_NEAR(found[k].score, 1.0 / (1.0 + std::exp(-(5.0 - static_cast<double>(k)))), 1e-6);
    EXPECT_NEAR(a.cx, b.cx, 1e-5);
    EXPECT_NEAR(a.cy, b.cy, 1e-5);
    EXPECT_NEAR(a.cz, b.cz, 1e-6);
    EXPECT_NEAR(a.l, b.l, 1e-5);
    EXPECT_NEAR(a.w, b.w, 1e-5);
    EXPECT_NEAR(a.h, b.h, 1e-5);
    EXPECT_NEAR(std::abs(wrap_angle(a.yaw - b.yaw)), 0.0, 1e-5);
  }
  // A second peak next to the first is suppressed by the 3 x 3 maximum; a low score is cut by min_score.
  const std::int64_t cell = t.index[0].item<std::int64_t>();
  logits[0][cell / g.cols()][cell % g.cols() + 1] = 4.5;
  EXPECT_EQ(decode_centers(logits, regression, g, 10, 0.5).size(), 3u);
  EXPECT_EQ(decode_centers(logits, regression, g, 10, 0.97).size(), 2u);  // scores 0.993, 0.982, 0.953: the third is cut
  EXPECT_EQ(decode_centers(logits, regression, g, 1, 0.1).size(), 1u);
  EXPECT_THROW(decode_centers(logits, regression, g, 0, 0.1), UsageError);
  EXPECT_THROW(decode_centers(logits.slice(1, 0, 10), regression, g), Error);
}

}  // namespace
}  // namespace psa::trainer::det
