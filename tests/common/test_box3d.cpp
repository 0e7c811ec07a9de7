#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "psa/common/box3d.hpp"

TEST(Box3D, ContainsRespectsHeading) {
  psa::Box3D b{0, 0, 0, 4, 2, 1.5, std::numbers::pi / 2};  // length along +y after rotation
  EXPECT_TRUE(b.contains(0, 1.9, 0));
  EXPECT_FALSE(b.contains(1.9, 0, 0));
  EXPECT_TRUE(b.contains(0.99, 0, 0.74));
  EXPECT_FALSE(b.contains(0, 0, 0.8));
  EXPECT_TRUE(b.contains(0, 0, 0.8, 0.06));
  EXPECT_DOUBLE_EQ(b.volume(), 12.0);
}

TEST(Box3D, CornersAreCounterClockwise) {
  psa::Box3D b{1, 2, 0, 4, 2, 1, 0};
  auto c = b.bev_corners();
  EXPECT_DOUBLE_EQ(c[0][0], 3);
  EXPECT_DOUBLE_EQ(c[0][1], 3);
  double area2 = 0;
  for (int k = 0; k < 4; ++k) area2 += c[k][0] * c[(k + 1) % 4][1] - c[(k + 1) % 4][0] * c[k][1];
  EXPECT_NEAR(area2 / 2, 8.0, 1e-12);  // positive: counter-clockwise
}

TEST(Box3D, WrapAngle) {
  EXPECT_NEAR(psa::wrap_angle(3 * std::numbers::pi), -std::numbers::pi, 1e-12);
  EXPECT_NEAR(psa::wrap_angle(-0.5), -0.5, 1e-15);
  EXPECT_NEAR(psa::wrap_angle(2 * std::numbers::pi + 0.25), 0.25, 1e-12);
}
