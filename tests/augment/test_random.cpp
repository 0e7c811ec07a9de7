#include <gtest/gtest.h>

#include <set>

#include "psa/augment/random.hpp"

using psa::augment::Rng;

TEST(AugmentRandom, SameSeedSameStreamDifferentSeedDifferent) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const auto x = a.bits();
    EXPECT_EQ(x, b.bits());
    differs |= x != c.bits();
  }
  EXPECT_TRUE(differs);
}

TEST(AugmentRandom, FixedOutputAcrossPlatforms) {
  // Pinned values: a change of engine, seeding or transform would silently change every experiment's views.
  Rng rng(1);
  EXPECT_EQ(rng.bits(), 12966619160104079557ull);
  EXPECT_EQ(rng.bits(), 9600361134598540522ull);
  EXPECT_DOUBLE_EQ(rng.uniform(), 0.5741057000197225);
  EXPECT_NEAR(rng.normal(), -0.44632724828118453, 1e-15);  // log/cos may differ in the last bit between libms
  EXPECT_EQ(psa::augment::frame_seed(7, "00/000000"), 3502514765853635102ull);
  EXPECT_NE(psa::augment::frame_seed(7, "00/000000"), psa::augment::frame_seed(7, "00/000001"));
}

TEST(AugmentRandom, UniformAndBelowStayInRange) {
  Rng rng(3);
  double sum = 0;
  std::set<std::uint64_t> seen;
  for (int i = 0; i < 20000; ++i) {
    const double u = rng.uniform(-0.25, 0.02);
    ASSERT_GE(u, -0.25);
    ASSERT_LT(u, 0.02);
    sum += u;
    const auto k = rng.below(7);
    ASSERT_LT(k, 7u);
    seen.insert(k);
  }
  EXPECT_NEAR(sum / 20000, -0.115, 0.005);
  EXPECT_EQ(seen.size(), 7u);
  EXPECT_EQ(rng.below(1), 0u);
}

TEST(AugmentRandom, NormalHasUnitVarianceAndWeightedFollowsWeights) {
  Rng rng(5);
  double s = 0, s2 = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double v = rng.normal();
    s += v;
    s2 += v * v;
  }
  EXPECT_NEAR(s / n, 0.0, 0.03);
  EXPECT_NEAR(s2 / n, 1.0, 0.05);
  const double weights[] = {0.6, 0.2, 0.2, 0.0};
  int counts[4] = {0, 0, 0, 0};
  for (int i = 0; i < n; ++i) ++counts[rng.weighted(weights, 4)];
  EXPECT_NEAR(counts[0] / double(n), 0.6, 0.02);
  EXPECT_NEAR(counts[1] / double(n), 0.2, 0.02);
  EXPECT_EQ(counts[3], 0);
}
