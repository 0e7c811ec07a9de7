// Bird's-eye IoU of rotated boxes and heading errors.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "psa/preprocess/boxes/bev_iou.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"

using namespace psa::preprocess;

namespace {
psa::Box3D box(double cx, double cy, double l, double w, double yaw) {
  psa::Box3D b;
  b.cx = cx, b.cy = cy, b.l = l, b.w = w, b.h = 1.5, b.yaw = yaw;
  return b;
}
constexpr double kPi = std::numbers::pi;
}  // namespace

TEST(BevIou, KnownOverlaps) {
  EXPECT_NEAR(bev_iou(box(1, 2, 4, 2, 0.3), box(1, 2, 4, 2, 0.3)), 1.0, 1e-12);
  EXPECT_NEAR(bev_iou(box(1, 2, 4, 2, 0.3), box(1, 2, 4, 2, 0.3 + kPi)), 1.0, 1e-12);  // heading has no front
  EXPECT_NEAR(bev_iou(box(1, 2, 4, 2, 0), box(1, 2, 2, 4, kPi / 2)), 1.0, 1e-12);    // l and w swapped
  EXPECT_DOUBLE_EQ(bev_iou(box(0, 0, 2, 2, 0), box(5, 0, 2, 2, 0)), 0.0);
  // Shifted by half a length: intersection 1 x 2 of union 2 x 2 + 2 x 2 - 2.
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2, 0), box(1, 0, 2, 2, 0)), 2.0 / 6.0, 1e-12);
  // A unit square turned 45 degrees inside a 2 x 2 square: the turned square's corners reach 0.707.
  EXPECT_NEAR(bev_intersection_area(box(0, 0, 2, 2, 0), box(0, 0, 1, 1, kPi / 4)), 1.0, 1e-12);
  EXPECT_NEAR(bev_iou(box(0, 0, 2, 2, 0), box(0, 0, 1, 1, kPi / 4)), 0.25, 1e-12);
  // Two 2 x 2 squares, one turned 45 degrees: the overlap is the regular octagon of side 2 (sqrt 2 - 1).
  const double octagon = 2 * (1 + std::sqrt(2.0)) * std::pow(2 * (std::sqrt(2.0) - 1), 2);
  EXPECT_NEAR(bev_intersection_area(box(0, 0, 2, 2, 0), box(0, 0, 2, 2, kPi / 4)), octagon, 1e-9);
  // Degenerate footprints have no area.
  EXPECT_DOUBLE_EQ(bev_iou(box(0, 0, 0, 0, 0), box(0, 0, 0, 0, 0)), 0.0);
  EXPECT_DOUBLE_EQ(bev_iou(box(0, 0, 3, 0, 0), box(0, 0, 3, 1, 0)), 0.0);
}

TEST(BevIou, SymmetricAndBounded) {
  for (int k = 0; k < 50; ++k) {
    const auto a = box(0.1 * k, -0.05 * k, 1 + 0.1 * k, 0.5 + 0.03 * k, 0.2 * k);
    const auto b = box(0.5, 0.2, 3, 1.5, -0.1 * k);
    const double ab = bev_iou(a, b), ba = bev_iou(b, a);
    EXPECT_NEAR(ab, ba, 1e-9);
    EXPECT_GE(ab, 0);
    EXPECT_LE(ab, 1);
  }
}

TEST(YawError, WrapsModuloHalfAndQuarterTurns) {
  const double d = kPi / 180;
  EXPECT_NEAR(yaw_error_mod180_deg(10 * d, 190 * d), 0, 1e-9);
  EXPECT_NEAR(yaw_error_mod180_deg(5 * d, 175 * d), 10, 1e-9);
  EXPECT_NEAR(yaw_error_mod180_deg(-80 * d, 80 * d), 20, 1e-9);
  EXPECT_NEAR(yaw_error_mod180_deg(0, 90 * d), 90, 1e-9);
  EXPECT_NEAR(yaw_error_mod90_deg(0, 90 * d), 0, 1e-9);
  EXPECT_NEAR(yaw_error_mod90_deg(3 * d, 87 * d), 6, 1e-9);
  EXPECT_NEAR(yaw_error_mod90_deg(0, 45 * d), 45, 1e-9);
}
