// Bird's-eye registration of two scans of one object (bev_alignment.hpp): an L-shaped outline seen whole and then
// with part of its long side gone, as a passing object shows it, where the centroid difference is off by a
// quarter metre and ICP recovers the true motion; no overlap, empty input and the point order.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "psa/preprocess/boxes/bev_alignment.hpp"

namespace psa::preprocess {
namespace {

// An L: 4 m along x and 1.8 m along y from the corner, sampled every 2 cm; `long_side` metres of the x side kept.
std::vector<Eigen::Vector2d> l_shape(const Eigen::Vector2d& corner, double long_side) {
  std::vector<Eigen::Vector2d> out;
  for (double s = 0; s <= long_side + 1e-9; s += 0.02) out.push_back(corner + Eigen::Vector2d(s, 0));
  for (double s = 0.02; s <= 1.8 + 1e-9; s += 0.02) out.push_back(corner + Eigen::Vector2d(0, s));
  return out;
}

Eigen::Vector2d centroid(const std::vector<Eigen::Vector2d>& points) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& p : points) c += p;
  return c / static_cast<double>(points.size());
}

TEST(BevAlignment, RecoversTheMotionWhereTheCentroidIsBiased) {
  const Eigen::Vector2d motion(1.3, -0.4);
  const auto fixed = l_shape({10.0, 5.0}, 4.0);
  const auto moving = l_shape(Eigen::Vector2d(10.0, 5.0) + motion, 2.5);  // 1.5 m of the long side not seen
  const Eigen::Vector2d initial = centroid(moving) - centroid(fixed);
  ASSERT_GT((initial - motion).norm(), 0.25);  // the centroid difference is biased
  const Eigen::Vector2d d = align_translation_2d(fixed, moving, initial);
  EXPECT_NEAR(d.x(), motion.x(), 0.02);
  EXPECT_NEAR(d.y(), motion.y(), 0.02);
}

TEST(BevAlignment, IdenticalSetsGiveZeroFromANearbyStart) {
  const auto fixed = l_shape({-3.0, 2.0}, 4.0);
  const Eigen::Vector2d d = align_translation_2d(fixed, fixed, {0.3, -0.2});
  EXPECT_NEAR(d.norm(), 0.0, 0.01);
}

TEST(BevAlignment, NoOverlapOrNoPointsKeepsTheInitialGuess) {
  const auto fixed = l_shape({0.0, 0.0}, 4.0);
  const auto far = l_shape({30.0, 30.0}, 4.0);
  const Eigen::Vector2d initial(0.5, 0.5);
  EXPECT_EQ(align_translation_2d(fixed, far, initial), initial);  // nothing within a gate
  EXPECT_EQ(align_translation_2d({}, far, initial), initial);
  EXPECT_EQ(align_translation_2d(fixed, {}, initial), initial);
  BevAlignmentParams no_gates;
  no_gates.gates.clear();
  EXPECT_EQ(align_translation_2d(fixed, fixed, initial, no_gates), initial);
}

TEST(BevAlignment, TooFewMatchesKeepTheInitialGuess) {
  // Only the corner region overlaps: the moving set's far part has no partner, fewer than a third match.
  const auto fixed = l_shape({0.0, 0.0}, 0.3);
  const auto moving = l_shape({0.0, 0.0}, 12.0);
  BevAlignmentParams p;
  p.gates = {0.25};
  const Eigen::Vector2d initial(0.05, 0.0);
  EXPECT_EQ(align_translation_2d(fixed, moving, initial, p), initial);
}

TEST(BevAlignment, TheResultDoesNotDependOnThePointOrder) {
  const auto fixed = l_shape({10.0, 5.0}, 4.0);
  auto moving = l_shape({11.3, 4.6}, 2.5);
  const Eigen::Vector2d initial = centroid(moving) - centroid(fixed);
  const Eigen::Vector2d a = align_translation_2d(fixed, moving, initial);
  std::mt19937 rng(3);
  std::shuffle(moving.begin(), moving.end(), rng);
  auto shuffled_fixed = fixed;
  std::shuffle(shuffled_fixed.begin(), shuffled_fixed.end(), rng);
  const Eigen::Vector2d b = align_translation_2d(shuffled_fixed, moving, initial);
  EXPECT_NEAR(a.x(), b.x(), 1e-12);
  EXPECT_NEAR(a.y(), b.y(), 1e-12);
}

}  // namespace
}  // namespace psa::preprocess
