// The other rectangle fitters (CGAL minimum-area, PCA), the canonical form, and BoxFitter's z handling.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "boxes_test_util.hpp"
#include "psa/common/error.hpp"
#include "psa/preprocess/boxes/bev_rectangle.hpp"
#include "psa/preprocess/boxes/box_fit.hpp"
#include "psa/preprocess/boxes/min_area_rectangle.hpp"
#include "psa/preprocess/boxes/pca_rectangle.hpp"

using namespace psa::preprocess;
using psa::test::deg;
using psa::test::XY;

namespace {
// Heading difference modulo a half turn, radians.
double yaw_gap(double a, double b) {
  const double d = std::fmod(std::abs(a - b), std::numbers::pi);
  return std::min(d, std::numbers::pi - d);
}
}  // namespace

TEST(BevRectangle, CanonicalFormSwapsAndWraps) {
  const auto r = canonical_rectangle({1, 2, 1.0, 3.0, deg(170)});
  EXPECT_DOUBLE_EQ(r.l, 3.0);
  EXPECT_DOUBLE_EQ(r.w, 1.0);
  EXPECT_NEAR(r.yaw, deg(80), 1e-12);  // 170 + 90 = 260 = 80 + 180
  EXPECT_NEAR(canonical_rectangle({0, 0, 2, 1, -deg(30)}).yaw, deg(150), 1e-12);
  EXPECT_NEAR(canonical_rectangle({0, 0, 2, 1, deg(180)}).yaw, 0, 1e-12);
  EXPECT_NEAR(wrap_half_turn(7 * std::numbers::pi - 1e-17), 0, 1e-9);
  const double w = wrap_half_turn(std::nextafter(std::numbers::pi, 0.0));
  EXPECT_GE(w, 0);
  EXPECT_LT(w, std::numbers::pi);
}

TEST(BevRectangle, FromExtentsAndToBox) {
  const auto r = rectangle_from_extents(deg(90), -1, 3, -0.5, 0.5);  // 4 m along +y, centred at (0, 1)
  EXPECT_NEAR(r.cx, 0, 1e-12);
  EXPECT_NEAR(r.cy, 1, 1e-12);
  EXPECT_DOUBLE_EQ(r.l, 4);
  EXPECT_DOUBLE_EQ(r.w, 1);
  EXPECT_NEAR(r.yaw, deg(90), 1e-12);
  const auto b = to_box3d(r, -1.7, 0.1);
  EXPECT_NEAR(b.h, 1.8, 1e-12);
  EXPECT_NEAR(b.cz, -0.8, 1e-12);
  EXPECT_TRUE(enclosing_rectangle({}, {}, 0.3).l == 0);
}

TEST(MinAreaRectangle, RecoversAnyAngleExactly) {
  for (double a : {0.0, 17.3, 45.0, 89.9, 123.4}) {
    const XY pts = psa::test::rectangle_outline(-7, 30, 5.1, 2.2, deg(a), 10);
    const auto r = fit_min_area_rectangle(pts.x, pts.y);
    EXPECT_NEAR(r.l, 5.1, 1e-4) << a;
    EXPECT_NEAR(r.w, 2.2, 1e-4) << a;
    EXPECT_NEAR(r.cx, -7, 1e-4) << a;
    EXPECT_NEAR(r.cy, 30, 1e-4) << a;
    EXPECT_LT(yaw_gap(r.yaw, deg(a)), 1e-5) << a;
  }
}

TEST(MinAreaRectangle, DegenerateInputs) {
  XY one;
  one.push(2, 3);
  const auto a = fit_min_area_rectangle(one.x, one.y);
  EXPECT_DOUBLE_EQ(a.l, 0);
  EXPECT_DOUBLE_EQ(a.cx, 2);
  XY line;
  for (int i = 0; i < 5; ++i) line.push(i, 2 * i);
  const auto b = fit_min_area_rectangle(line.x, line.y);
  EXPECT_NEAR(b.l, std::sqrt(80.0), 1e-5);
  EXPECT_NEAR(b.w, 0, 1e-5);
  EXPECT_NEAR(b.yaw, std::atan2(2, 1), 1e-6);
  EXPECT_THROW(fit_min_area_rectangle({}, {}), psa::Error);
  const std::vector<float> x{0, std::nanf("")}, y{0, 1};
  EXPECT_THROW(fit_min_area_rectangle(x, y), psa::Error);
}

TEST(PcaRectangle, FollowsThePrincipalAxis) {
  // A full outline is symmetric, so its principal axis is the long edge.
  const XY pts = psa::test::rectangle_outline(3, -3, 6, 1.5, deg(33), 40);
  const auto r = fit_pca_rectangle(pts.x, pts.y);
  EXPECT_NEAR(r.yaw, deg(33), 1e-4);
  EXPECT_NEAR(r.l, 6, 1e-3);
  EXPECT_NEAR(r.w, 1.5, 1e-3);
  // An L-shaped view pulls PCA off the heading (why it is not the default).
  const XY view = psa::test::rectangle_outline(3, -3, 4.5, 1.8, deg(33), 40, false);
  EXPECT_GT(std::abs(fit_pca_rectangle(view.x, view.y).yaw - deg(33)), deg(2));
  XY one;
  one.push(1, 1);
  EXPECT_DOUBLE_EQ(fit_pca_rectangle(one.x, one.y).yaw, 0);
  const std::vector<float> x{0, 1}, y{0};
  EXPECT_THROW(fit_pca_rectangle(x, y), psa::Error);
}

TEST(BoxFitter, EveryMethodGivesACanonicalEnclosingBox) {
  psa::PointCloud cloud;
  const XY pts = psa::test::jittered(psa::test::rectangle_outline(10, 4, 4, 1.7, deg(71), 30, false), 0.02, 1);
  for (std::size_t i = 0; i < pts.size(); ++i) cloud.push_back(pts.x[i], pts.y[i], -1.5f + 0.01f * (i % 150), 0);
  const double zmin = *std::min_element(cloud.z.begin(), cloud.z.end());
  const double zmax = *std::max_element(cloud.z.begin(), cloud.z.end());
  ASSERT_GT(zmax - zmin, 0.5);
  std::vector<std::uint32_t> idx(cloud.size());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<std::uint32_t>(i);
  for (const auto& m : fit_method_names()) {
    BoxFitParams p;
    p.method = m;
    BoxFitter fitter(p);
    EXPECT_EQ(fit_method_name(fitter.method()), m);
    const psa::Box3D b = fitter.fit(cloud, idx);
    EXPECT_GE(b.l, b.w) << m;
    EXPECT_GE(b.yaw, 0) << m;
    EXPECT_LT(b.yaw, std::numbers::pi) << m;
    EXPECT_NEAR(b.h, zmax - zmin, 1e-6) << m;
    EXPECT_NEAR(b.cz, (zmax + zmin) / 2, 1e-6) << m;
    for (std::size_t i = 0; i < cloud.size(); ++i)
      EXPECT_TRUE(b.contains(cloud.x[i], cloud.y[i], cloud.z[i], 1e-4)) << m << " point " << i;
  }
  // The L-shape methods find the heading of this view; PCA does not.
  EXPECT_NEAR(BoxFitter{}.fit(cloud, idx).yaw, deg(71), deg(1.5));
}

TEST(BoxFitter, GroundBottomOption) {
  psa::PointCloud cloud;
  for (int i = 0; i < 20; ++i) cloud.push_back(static_cast<float>(i % 5), static_cast<float>(i / 5), -1.2f + 0.05f * i, 0);
  const std::vector<std::uint32_t> idx{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19};
  BoxFitParams p;
  p.z_range = "ground";
  BoxFitter fitter(p);
  const auto on_ground = fitter.fit(cloud, idx, -1.7);
  EXPECT_NEAR(on_ground.cz - on_ground.h / 2, -1.7, 1e-6);
  EXPECT_NEAR(on_ground.cz + on_ground.h / 2, -1.2 + 0.05 * 19, 1e-6);
  // The bottom never rises above the lowest point, and without a ground height the cluster extent is used.
  EXPECT_NEAR(fitter.fit(cloud, idx, -1.0).cz - fitter.fit(cloud, idx, -1.0).h / 2, -1.2, 1e-6);
  EXPECT_NEAR(fitter.fit(cloud, idx).cz - fitter.fit(cloud, idx).h / 2, -1.2, 1e-6);
  EXPECT_NEAR(BoxFitter{}.fit(cloud, idx, -1.7).cz - BoxFitter{}.fit(cloud, idx, -1.7).h / 2, -1.2, 1e-6);
  EXPECT_THROW(fitter.fit(cloud, {}), psa::Error);
  const std::vector<std::uint32_t> bad{0, 99};
  EXPECT_THROW(fitter.fit(cloud, bad), psa::Error);
}

TEST(BoxFitter, BadParameters) {
  BoxFitParams p;
  p.method = "ransac";
  EXPECT_THROW(BoxFitter{p}, psa::UsageError);
  p = {};
  p.z_range = "sky";
  EXPECT_THROW(BoxFitter{p}, psa::UsageError);
  p = {};
  p.angle_step_deg = 0;
  EXPECT_THROW(BoxFitter{p}, psa::UsageError);
  EXPECT_EQ(parse_fit_method("minarea"), FitMethod::minarea);
  EXPECT_EQ(BoxFitParams{}.lshape().criterion, LShapeCriterion::closeness);
  p = {};
  p.method = "lshape-variance";
  EXPECT_EQ(p.lshape().criterion, LShapeCriterion::variance);
}
