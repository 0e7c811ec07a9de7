#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "psa/synth/random.hpp"

using psa::synth::derive_seed;
using psa::synth::Rng;

TEST(SynthRandom, GoldenValuesPinTheDatasets) {
  // These values define every generated dataset; a change here changes every file psa-synth writes.
  Rng r(42);
  EXPECT_DOUBLE_EQ(r.uniform(), 0.75515553295453897);
  EXPECT_DOUBLE_EQ(r.normal(), 0.019241066361427629);
  EXPECT_EQ(r.below(1000), 136);
  EXPECT_DOUBLE_EQ(r.exponential(2.0), 4.6716420034502759);
  EXPECT_EQ(derive_seed(1, 2, 3, 4), 15374388949593934587ULL);
}

TEST(SynthRandom, SameSeedSameStreamDifferentSeedDifferent) {
  Rng a(7), b(7), c(8);
  for (int i = 0; i < 100; ++i) {
    const double x = a.uniform();
    EXPECT_EQ(x, b.uniform());
    if (i == 0) {
      EXPECT_NE(x, c.uniform());
    }
  }
}

TEST(SynthRandom, DerivedSeedsSeparateStreams) {
  std::set<std::uint64_t> seen;
  for (std::uint64_t s = 0; s < 4; ++s)
    for (std::uint64_t a = 0; a < 8; ++a)
      for (std::uint64_t b = 0; b < 8; ++b) seen.insert(derive_seed(s, a, b));
  EXPECT_EQ(seen.size(), 4u * 8u * 8u);
  EXPECT_NE(derive_seed(0, 1, 2), derive_seed(0, 2, 1));  // order matters: (sequence, frame) != (frame, sequence)
}

TEST(SynthRandom, DistributionsHaveTheRightMoments) {
  Rng r(1);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0, se = 0;
  double umin = 1, umax = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    umin = std::min(umin, u);
    umax = std::max(umax, u);
    su += u;
    const double g = r.normal();
    sn += g;
    sn2 += g * g;
    se += r.exponential(0.5);
  }
  EXPECT_GE(umin, 0.0);
  EXPECT_LT(umax, 1.0);
  EXPECT_NEAR(su / n, 0.5, 0.005);
  EXPECT_NEAR(sn / n, 0.0, 0.01);
  EXPECT_NEAR(sn2 / n, 1.0, 0.01);
  EXPECT_NEAR(se / n, 0.5, 0.005);
}

TEST(SynthRandom, IntegersAndClippingStayInRange) {
  Rng r(3);
  std::set<int> seen;
  for (int i = 0; i < 5000; ++i) {
    const int v = r.below(7);
    ASSERT_GE(v, 0);
    ASSERT_LT(v, 7);
    seen.insert(v);
    const int w = r.between(-2, 2);
    ASSERT_GE(w, -2);
    ASSERT_LE(w, 2);
    const double c = r.clipped_normal(0.02, 3.0);
    ASSERT_LE(std::abs(c), 0.06 + 1e-15);
  }
  EXPECT_EQ(seen.size(), 7u);
  EXPECT_EQ(r.below(1), 0);
  EXPECT_EQ(r.below(0), 0);
}
