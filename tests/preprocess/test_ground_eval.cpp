#include <gtest/gtest.h>

#include "psa/common/error.hpp"
#include "psa/preprocess/ground/ground_eval.hpp"

using psa::preprocess::score_ground;

TEST(GroundEval, HandComputedProtocols) {
  // labels: road, car, vegetation low, vegetation high, unlabelled, outlier, terrain
  std::vector<std::uint32_t> labels{40, 10, 70, 70, 0, 1, 72 | (3u << 16)};
  std::vector<float> z{-1.7f, -1.0f, -1.5f, 0.5f, -1.7f, -1.7f, -1.7f};
  std::vector<std::uint8_t> est{1, 0, 1, 0, 1, 1, 0};
  const auto s = score_ground(est, labels, z);
  // strict: gt ground = {0, 6}; est = {0, 2, 4, 5}
  EXPECT_EQ(s.strict.tp, 1u);
  EXPECT_EQ(s.strict.fp, 3u);
  EXPECT_EQ(s.strict.fn, 1u);
  EXPECT_EQ(s.strict.tn, 2u);
  EXPECT_DOUBLE_EQ(s.strict.precision(), 0.25);
  EXPECT_DOUBLE_EQ(s.strict.recall(), 0.5);
  EXPECT_NEAR(s.strict.f1(), 2 * 0.25 * 0.5 / 0.75, 1e-12);
  // patchwork: points 4, 5 left out; low vegetation (2) counts as ground.
  EXPECT_EQ(s.patchwork.tp, 2u);
  EXPECT_EQ(s.patchwork.fp, 0u);
  EXPECT_EQ(s.patchwork.fn, 1u);
  EXPECT_EQ(s.patchwork.tn, 2u);
}

TEST(GroundEval, EmptyAndMismatch) {
  const auto s = score_ground({}, {}, {});
  EXPECT_EQ(s.strict.f1(), 0.0);
  EXPECT_THROW(score_ground({1, 0}, {40}, {0, 0}), psa::Error);
  EXPECT_DOUBLE_EQ(psa::preprocess::mask_agreement({1, 0, 1, 1}, {1, 1, 1, 0}), 0.5);
}
