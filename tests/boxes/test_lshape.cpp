// L-shape fitting: exact recovery of rectangles, degenerate inputs, the canonical form, and that the fast
// search returns exactly what the exhaustive one does.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "boxes_test_util.hpp"
#include "psa/common/error.hpp"
#include "psa/preprocess/boxes/lshape_fit.hpp"

using psa::preprocess::BevRectangle;
using psa::preprocess::LShapeCriterion;
using psa::preprocess::LShapeFitter;
using psa::preprocess::LShapeParams;
using psa::test::deg;
using psa::test::XY;

namespace {

constexpr LShapeCriterion kCriteria[] = {LShapeCriterion::closeness, LShapeCriterion::area, LShapeCriterion::variance};

LShapeParams with(LShapeCriterion c, bool exhaustive = false) {
  LShapeParams p;
  p.criterion = c;
  p.exhaustive = exhaustive;
  return p;
}

// Every point inside the rectangle grown by `tol` metres.
bool encloses(const BevRectangle& r, const XY& pts, double tol) {
  const double c = std::cos(r.yaw), s = std::sin(r.yaw);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double dx = pts.x[i] - r.cx, dy = pts.y[i] - r.cy;
    if (std::abs(c * dx + s * dy) > r.l / 2 + tol || std::abs(-s * dx + c * dy) > r.w / 2 + tol) return false;
  }
  return true;
}

}  // namespace

class LShapeExactRecovery : public ::testing::TestWithParam<std::tuple<LShapeCriterion, double, bool>> {};

TEST_P(LShapeExactRecovery, RectangleOnTheGridComesBackExactly) {
  const auto [criterion, yaw_deg, all_edges] = GetParam();
  const XY pts = psa::test::rectangle_outline(12.3, -4.5, 4.2, 1.8, deg(yaw_deg), 40, all_edges);
  for (bool exhaustive : {false, true}) {
    LShapeFitter fitter(with(criterion, exhaustive));
    const auto r = fitter.fit(pts.x, pts.y);
    ASSERT_FALSE(r.degenerate);
    EXPECT_EQ(r.angle_index, static_cast<int>(std::lround(yaw_deg * 10))) << "exhaustive " << exhaustive;
    EXPECT_NEAR(r.rect.yaw, deg(yaw_deg), 1e-9);
    EXPECT_NEAR(r.rect.l, 4.2, 1e-4);
    EXPECT_NEAR(r.rect.w, 1.8, 1e-4);
    EXPECT_NEAR(r.rect.cx, 12.3, 1e-4);
    EXPECT_NEAR(r.rect.cy, -4.5, 1e-4);
  }
}

INSTANTIATE_TEST_SUITE_P(Angles, LShapeExactRecovery,
                         ::testing::Combine(::testing::ValuesIn(kCriteria), ::testing::Values(0.0, 45.0, 89.9),
                                            ::testing::Bool()));

TEST(LShape, HeadingBeyondNinetyDegreesComesFromTheLongEdge) {
  // 120 degrees is 30 degrees on the search grid with the long edge along e2: the fit turns it back.
  const XY pts = psa::test::rectangle_outline(-3, 7, 4.6, 1.9, deg(120), 30);
  const auto r = psa::preprocess::fit_lshape(pts.x, pts.y);
  EXPECT_EQ(r.angle_index, 300);
  EXPECT_NEAR(r.rect.yaw, deg(120), 1e-9);
  EXPECT_NEAR(r.rect.l, 4.6, 1e-4);
  EXPECT_NEAR(r.rect.w, 1.9, 1e-4);
}

TEST(LShape, NoisyCarFromAnLShapedViewWithinAFewTenthsOfADegree) {
  const XY pts = psa::test::jittered(psa::test::rectangle_outline(15, 6, 4.4, 1.8, deg(23.4), 60, false), 0.02, 5);
  const auto r = psa::preprocess::fit_lshape(pts.x, pts.y);
  EXPECT_NEAR(r.rect.yaw, deg(23.4), deg(1.0));
  EXPECT_NEAR(r.rect.l, 4.4, 0.1);
  EXPECT_NEAR(r.rect.w, 1.8, 0.1);
}

TEST(LShape, SquareTiesGoToTheFirstAngle) {
  // A square matches at 0 and at 90 degrees alike; the reference keeps the first maximum.
  const XY pts = psa::test::rectangle_outline(5, 5, 2, 2, 0, 20);
  for (auto c : kCriteria)
    for (bool exhaustive : {false, true}) {
      const auto r = LShapeFitter(with(c, exhaustive)).fit(pts.x, pts.y);
      EXPECT_EQ(r.angle_index, 0) << psa::preprocess::criterion_name(c) << " exhaustive " << exhaustive;
      EXPECT_NEAR(r.rect.yaw, 0, 1e-12);
    }
}

TEST(LShape, OnePointAndIdenticalPoints) {
  for (int n : {1, 7}) {
    XY pts;
    for (int i = 0; i < n; ++i) pts.push(3.5, -2.25);
    for (auto c : kCriteria) {
      const auto r = LShapeFitter(with(c)).fit(pts.x, pts.y);
      EXPECT_TRUE(r.degenerate);
      EXPECT_EQ(r.angle_index, -1);
      EXPECT_DOUBLE_EQ(r.rect.cx, 3.5);
      EXPECT_DOUBLE_EQ(r.rect.cy, -2.25);
      EXPECT_DOUBLE_EQ(r.rect.l, 0);
      EXPECT_DOUBLE_EQ(r.rect.w, 0);
      EXPECT_DOUBLE_EQ(r.rect.yaw, 0);
    }
  }
}

TEST(LShape, TwoPointsAndCollinearPointsGiveTheSegment) {
  XY two;
  two.push(1, 1);
  two.push(1 + 3 * std::cos(deg(150)), 1 + 3 * std::sin(deg(150)));
  // Exactly collinear in float (multiples of 1/4 and 1/2 along direction (1, 2)).
  XY line;
  for (int i = 0; i < 25; ++i) line.push(-4 + 0.25 * i, 2 + 0.5 * i);
  for (auto c : kCriteria) {
    const auto a = LShapeFitter(with(c)).fit(two.x, two.y);
    EXPECT_TRUE(a.degenerate);
    EXPECT_NEAR(a.rect.l, 3, 1e-5);
    EXPECT_NEAR(a.rect.w, 0, 1e-5);
    EXPECT_NEAR(a.rect.yaw, deg(150), 1e-5);
    const auto b = LShapeFitter(with(c)).fit(line.x, line.y);
    EXPECT_TRUE(b.degenerate);
    EXPECT_NEAR(b.rect.l, 6 * std::sqrt(5.0), 1e-5);
    EXPECT_NEAR(b.rect.w, 0, 1e-6);
    EXPECT_NEAR(b.rect.yaw, std::atan2(2.0, 1.0), 1e-9);
    EXPECT_TRUE(encloses(b.rect, line, 1e-5));
  }
}

TEST(LShape, NearlyCollinearPointsGiveAThinBoxAlongTheLine) {
  // Float rounding puts these a few micrometres off the line: a sliver, which the closeness criterion
  // matches at every angle within d0 / length of the line; the tie rule picks the thinnest rectangle.
  XY line;
  for (int i = 0; i < 25; ++i) line.push(-4 + 0.2 * i * std::cos(deg(33.3)), 2 + 0.2 * i * std::sin(deg(33.3)));
  for (auto c : kCriteria) {
    const auto b = LShapeFitter(with(c)).fit(line.x, line.y);
    EXPECT_NEAR(b.rect.l, 4.8, 1e-4) << psa::preprocess::criterion_name(c);
    EXPECT_NEAR(b.rect.w, 0, 1e-4) << psa::preprocess::criterion_name(c);
    EXPECT_NEAR(b.rect.yaw, deg(33.3), 1e-5) << psa::preprocess::criterion_name(c);
    EXPECT_TRUE(encloses(b.rect, line, 1e-4));
  }
  // The reference tie rule takes the first angle of the plateau instead.
  LShapeParams first = with(LShapeCriterion::closeness);
  first.tie_break = psa::preprocess::LShapeTieBreak::first;
  const auto f = LShapeFitter(first).fit(line.x, line.y);
  EXPECT_GT(f.ties, 1);
  EXPECT_LT(f.angle_index, 333);
  EXPECT_GT(f.rect.w, 0.005);
}

TEST(LShape, ThreePointsGiveAnEnclosingRectangle) {
  XY tri;
  tri.push(0, 0);
  tri.push(2, 0.3);
  tri.push(0.5, 1.1);
  for (auto c : kCriteria) {
    const auto r = LShapeFitter(with(c)).fit(tri.x, tri.y);
    EXPECT_FALSE(r.degenerate);
    EXPECT_GE(r.rect.l, r.rect.w);
    EXPECT_GT(r.rect.w, 0);
    EXPECT_TRUE(encloses(r.rect, tri, 1e-5));
  }
}

TEST(LShape, CanonicalFormAndEnclosureOnRandomShapes) {
  // Rectangles and L-shapes at random poses with noise, and blobs with no L-shape at all.
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 60; ++trial) {
    XY pts;
    if (trial % 3 == 2) {
      pts = psa::test::random_blob(40 * u(rng) - 20, 40 * u(rng) - 20, 0.2 + 2 * u(rng), 5 + trial, trial);
    } else {
      pts = psa::test::jittered(psa::test::rectangle_outline(60 * u(rng) - 30, 60 * u(rng) - 30, 0.5 + 5 * u(rng),
                                                             0.3 + 2 * u(rng), 2 * std::numbers::pi * u(rng),
                                                             3 + trial % 20, trial % 3 == 0),
                                0.03 * u(rng), trial);
    }
    for (auto c : kCriteria) {
      const auto fast = LShapeFitter(with(c)).fit(pts.x, pts.y);
      const auto slow = LShapeFitter(with(c, true)).fit(pts.x, pts.y);
      EXPECT_EQ(fast.angle_index, slow.angle_index) << "trial " << trial << " " << psa::preprocess::criterion_name(c);
      EXPECT_GE(fast.rect.l, fast.rect.w);
      EXPECT_GE(fast.rect.yaw, 0);
      EXPECT_LT(fast.rect.yaw, std::numbers::pi);
      EXPECT_TRUE(encloses(fast.rect, pts, 1e-4)) << "trial " << trial;
    }
  }
}

TEST(LShape, BranchAndBoundPrunesMostAnglesOnACleanView) {
  const XY pts = psa::test::jittered(psa::test::rectangle_outline(8, 3, 4.5, 1.8, deg(61.7), 80, false), 0.01, 3);
  const auto r = psa::preprocess::fit_lshape(pts.x, pts.y);
  EXPECT_LT(r.evaluations, 200);  // of 901 angles
  const auto e = LShapeFitter(with(LShapeCriterion::closeness, true)).fit(pts.x, pts.y);
  EXPECT_EQ(e.evaluations, 901);
  EXPECT_EQ(r.angle_index, e.angle_index);
}

TEST(LShape, ExhaustiveScoreIsTheMaximumOfScoreAt) {
  const XY pts = psa::test::jittered(psa::test::rectangle_outline(1, 2, 3, 1.5, deg(12), 25, false), 0.02, 9);
  for (auto c : kCriteria) {
    LShapeFitter fitter(with(c, true));
    const auto r = fitter.fit(pts.x, pts.y);
    EXPECT_DOUBLE_EQ(fitter.score_at(pts.x, pts.y, r.angle_index), r.score);
    for (int k = 0; k < fitter.grid_size(); k += 7) EXPECT_LE(fitter.score_at(pts.x, pts.y, k), r.score);
  }
}

TEST(LShape, AngleStepSetsTheGrid) {
  LShapeParams p;
  EXPECT_EQ(LShapeFitter(p).grid_size(), 901);
  p.angle_step_deg = 1;
  EXPECT_EQ(LShapeFitter(p).grid_size(), 91);
  p.angle_step_deg = 0.7;
  EXPECT_EQ(LShapeFitter(p).grid_size(), 129);  // 0 .. 89.6 degrees
  p.angle_step_deg = 1;
  const XY pts = psa::test::rectangle_outline(0, 0, 3, 1, deg(37), 20);
  const auto r = LShapeFitter(p).fit(pts.x, pts.y);
  EXPECT_EQ(r.angle_index, 37);
  EXPECT_NEAR(r.rect.yaw, deg(37), 1e-9);
}

TEST(LShape, BadInputAndParameters) {
  LShapeFitter fitter;
  const std::vector<float> none, one{1.f}, two{1.f, 2.f};
  EXPECT_THROW(fitter.fit(none, none), psa::Error);
  try {
    fitter.fit(two, one);
    FAIL() << "mismatched sizes accepted";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("x has 2 entries, y has 1"), std::string::npos) << e.what();
  }
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  for (float bad : {nan, inf, -inf}) {
    const std::vector<float> x{0, 1, 2, bad, 4, 5}, y{0, 1, 0, 1, 0, 1};
    try {
      fitter.fit(x, y);
      FAIL() << "non-finite coordinate accepted";
    } catch (const psa::Error& e) {
      EXPECT_NE(std::string(e.what()).find("point 3 has a non-finite coordinate"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(fitter.score_at(two, two, 901), psa::Error);
  for (double step : {0.0, -1.0, 91.0, std::nan("")}) {
    LShapeParams p;
    p.angle_step_deg = step;
    EXPECT_THROW(LShapeFitter{p}, psa::UsageError) << step;
  }
  LShapeParams p;
  p.d0 = 0;
  EXPECT_THROW(LShapeFitter{p}, psa::UsageError);
  EXPECT_THROW(psa::preprocess::parse_criterion("closest"), psa::UsageError);
  EXPECT_EQ(psa::preprocess::parse_criterion("variance"), LShapeCriterion::variance);
}
