// Overlap of upright boxes: the bird's-eye intersection of rotated footprints, the 3-D IoU, and BEV NMS.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "psa/common/box_nms.hpp"
#include "psa/common/box_overlap.hpp"
#include "psa/common/error.hpp"

using psa::bev_intersection_area;
using psa::bev_iou;
using psa::box_iou_3d;
using psa::vertical_overlap;

namespace {
psa::Box3D box(double cx, double cy, double l, double w, double yaw, double cz = 0, double h = 1.5) {
  psa::Box3D b;
  b.cx = cx, b.cy = cy, b.cz = cz, b.l = l, b.w = w, b.h = h, b.yaw = yaw;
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

TEST(BoxIou3d, KnownOverlaps) {
  // Same footprint, heights overlapping by half: intersection 4 x 2 x 0.75 of union 2 x 12 - 6.
  EXPECT_NEAR(vertical_overlap(box(0, 0, 4, 2, 0, 0, 1.5), box(0, 0, 4, 2, 0, 0.75, 1.5)), 0.75, 1e-12);
  EXPECT_NEAR(box_iou_3d(box(0, 0, 4, 2, 0, 0, 1.5), box(0, 0, 4, 2, 0, 0.75, 1.5)), 6.0 / 18.0, 1e-12);
  EXPECT_NEAR(box_iou_3d(box(1, 2, 4, 2, 0.3, -1), box(1, 2, 4, 2, 0.3, -1)), 1.0, 1e-12);
  // Shifted by half a length and by 0.5 m up: intersection 2 x 2 x 1 = 4 of union 12 + 12 - 4.
  EXPECT_NEAR(box_iou_3d(box(0, 0, 4, 2, 0, 0, 1.5), box(2, 0, 4, 2, 0, 0.5, 1.5)), 4.0 / 20.0, 1e-12);
  // Touching or separated vertically: no volume in common.
  EXPECT_EQ(box_iou_3d(box(0, 0, 4, 2, 0, 0, 1.5), box(0, 0, 4, 2, 0, 1.5, 1.5)), 0.0);
  EXPECT_EQ(box_iou_3d(box(0, 0, 4, 2, 0, 0, 1.5), box(0, 0, 4, 2, 0, 5, 1.5)), 0.0);
  // A unit cube turned 45 degrees in a 2 x 2 x 1 box of the same height: 1 of 4.
  EXPECT_NEAR(box_iou_3d(box(0, 0, 2, 2, 0, 0, 1), box(0, 0, 1, 1, std::numbers::pi / 4, 0, 1)), 0.25, 1e-12);
  // Zero height or footprint: 0, not NaN.
  EXPECT_EQ(box_iou_3d(box(0, 0, 4, 2, 0, 0, 0), box(0, 0, 4, 2, 0, 0, 0)), 0.0);
  EXPECT_EQ(box_iou_3d(box(0, 0, 0, 2, 0), box(0, 0, 0, 2, 0)), 0.0);
}

TEST(BoxIou3d, NeverAboveTheBevIouAndSymmetric) {
  for (int k = 0; k < 50; ++k) {
    const auto a = box(0.1 * k, -0.05 * k, 1 + 0.1 * k, 0.5 + 0.03 * k, 0.2 * k, 0.02 * k, 1 + 0.01 * k);
    const auto b = box(0.5, 0.2, 3, 1.5, -0.1 * k, 0.3, 1.6);
    const double ab = box_iou_3d(a, b);
    EXPECT_NEAR(ab, box_iou_3d(b, a), 1e-9);
    EXPECT_GE(ab, 0);
    EXPECT_LE(ab, 1);
    // Equal heights and centres give the BEV IoU itself; otherwise the 3-D IoU is smaller.
    auto level = b;
    level.cz = a.cz;
    level.h = a.h;
    EXPECT_NEAR(box_iou_3d(a, level), bev_iou(a, level), 1e-9);
    EXPECT_LE(ab, bev_iou(a, b) + 1e-12);
  }
}

TEST(BevNms, KeepsTheBestOfEachOverlappingGroup) {
  // Two groups: three boxes around (0, 0) (IoU with the best: 1, 1/3 at a half-length shift), one far away.
  const std::vector<psa::Box3D> boxes = {box(0, 0, 2, 2, 0), box(0, 0, 2, 2, 0.01), box(1, 0, 2, 2, 0), box(10, 0, 2, 2, 0)};
  const std::vector<double> scores = {0.5, 0.9, 0.8, 0.1};
  EXPECT_EQ(psa::bev_nms(boxes, scores, 0.5), (std::vector<std::size_t>{1, 2, 3}));  // 0 overlaps 1 fully; 2 only 1/3
  EXPECT_EQ(psa::bev_nms(boxes, scores, 0.3), (std::vector<std::size_t>{1, 3}));     // now 1/3 is too much
  EXPECT_EQ(psa::bev_nms(boxes, scores, 1.0), (std::vector<std::size_t>{1, 2, 0, 3}));  // nothing exceeds 1: sorted only
  EXPECT_EQ(psa::bev_nms(boxes, scores, 0.5, 2), (std::vector<std::size_t>{1, 2}));
  // A box turned 90 degrees with swapped sides is the same footprint.
  EXPECT_EQ(psa::bev_nms(std::vector<psa::Box3D>{box(0, 0, 4, 2, 0), box(0, 0, 2, 4, std::numbers::pi / 2)}, std::vector<double>{0.2, 0.3}, 0.9),
            (std::vector<std::size_t>{1}));
  // Ties keep the lower index first; empty input; errors.
  EXPECT_EQ(psa::bev_nms(std::vector<psa::Box3D>{box(0, 0, 2, 2, 0), box(5, 0, 2, 2, 0)}, std::vector<double>{0.5, 0.5}, 0.5),
            (std::vector<std::size_t>{0, 1}));
  EXPECT_TRUE(psa::bev_nms({}, {}, 0.5).empty());
  EXPECT_THROW(psa::bev_nms(boxes, std::vector<double>{1, 2}, 0.5), psa::Error);
  EXPECT_THROW(psa::bev_nms(boxes, scores, 1.5), psa::UsageError);
  EXPECT_THROW(psa::bev_nms(boxes, std::vector<double>{0.1, NAN, 0.2, 0.3}, 0.5), psa::Error);
}
