#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "brute_force_hdbscan.hpp"
#include "psa/common/error.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/rand_index.hpp"

using psa::preprocess::HdbscanParams;

namespace {
// Blobs of different densities plus uniform noise; coordinates rounded to a grid so ties and duplicates occur.
std::vector<float> blobs(unsigned seed, std::size_t n, double grid) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, 1);
  const int centres = 2 + static_cast<int>(rng() % 5);
  std::vector<std::array<double, 4>> c;
  for (int k = 0; k < centres; ++k) c.push_back({u(rng) * 10, u(rng) * 10, u(rng) * 2, 0.1 + u(rng) * 0.5});
  std::vector<float> xyz;
  for (std::size_t i = 0; i < n; ++i) {
    double p[3];
    if (u(rng) < 0.15) {
      p[0] = u(rng) * 10, p[1] = u(rng) * 10, p[2] = u(rng) * 2;
    } else {
      const auto& cc = c[rng() % c.size()];
      for (int d = 0; d < 3; ++d) p[d] = cc[d] + cc[3] * g(rng);
    }
    for (double v : p) xyz.push_back(static_cast<float>(grid > 0 ? std::round(v / grid) * grid : v));
  }
  return xyz;
}
}  // namespace

TEST(Hdbscan, MatchesBruteForceOnRandomSetsWithTies) {
  int checked = 0;
  for (unsigned seed = 1; seed <= 25; ++seed) {
    const std::size_t n = seed == 25 ? 2000 : 40 + (seed * 97) % 700;  // one case at the 2,000-point bound
    const double grid = (seed % 3 == 0) ? 0.0 : (seed % 3 == 1 ? 0.05 : 0.2);  // 0.2 m grid: many duplicates
    const auto xyz = blobs(seed, n, grid);
    HdbscanParams p;
    p.min_cluster_size = 5 + static_cast<int>(seed % 4) * 5;
    p.min_samples = (seed % 2) ? 0 : 3 + static_cast<int>(seed % 7);
    p.cluster_selection_epsilon = (seed % 4) * 0.15;
    p.cluster_selection_method = (seed % 5 == 0) ? "leaf" : "eom";
    p.allow_single_cluster = seed % 6 == 0;
    const auto fast = psa::preprocess::hdbscan(xyz.data(), n, p);
    const auto ref = bf::hdbscan(xyz, p);
    ASSERT_EQ(fast.mst.size(), n - 1);
    std::vector<double> w;
    for (const auto& e : fast.mst) w.push_back(e.weight);
    ASSERT_EQ(w, ref.mst_weights) << "seed " << seed << ": spanning tree weights differ (not minimal)";
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(fast.core_distance[i], ref.core[i]) << "seed " << seed << " point " << i;
    EXPECT_TRUE(bf::same_partition(fast.labels, ref.labels)) << "seed " << seed << " n " << n;
    ++checked;
  }
  EXPECT_EQ(checked, 25);
}

TEST(Hdbscan, EmptyAndTooFewPoints) {
  HdbscanParams p;
  auto r = psa::preprocess::hdbscan(nullptr, 0, p);
  EXPECT_TRUE(r.labels.empty());
  EXPECT_EQ(r.num_clusters, 0);
  std::vector<float> xyz{0, 0, 0, 1, 0, 0, 0, 1, 0};
  r = psa::preprocess::hdbscan(xyz.data(), 3, p);  // fewer than min_cluster_size
  EXPECT_EQ(r.labels, (std::vector<std::int32_t>{-1, -1, -1}));
  EXPECT_EQ(r.mst.size(), 2u);
  r = psa::preprocess::hdbscan(xyz.data(), 1, p);
  EXPECT_EQ(r.labels, (std::vector<std::int32_t>{-1}));
}

TEST(Hdbscan, AllDuplicatesAreNoiseUnlessSingleClusterAllowed) {
  std::vector<float> xyz(3 * 100, 1.5f);
  HdbscanParams p;
  auto r = psa::preprocess::hdbscan(xyz.data(), 100, p);
  EXPECT_EQ(r.num_clusters, 0);
  for (auto l : r.labels) EXPECT_EQ(l, -1);
  p.allow_single_cluster = true;
  r = psa::preprocess::hdbscan(xyz.data(), 100, p);
  EXPECT_EQ(r.num_clusters, 1);
  for (auto l : r.labels) EXPECT_EQ(l, 0);
}

TEST(Hdbscan, TwoSeparatedBlobsAndNumbering) {
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0, 0.1f);
  std::vector<float> xyz;
  for (int i = 0; i < 300; ++i) {
    const float cx = i % 2 ? 10.f : 0.f;  // interleaved: cluster ids follow the smallest member index
    xyz.insert(xyz.end(), {cx + g(rng), g(rng), g(rng)});
  }
  HdbscanParams p;
  const auto r = psa::preprocess::hdbscan(xyz.data(), 300, p);
  ASSERT_EQ(r.num_clusters, 2);
  EXPECT_EQ(r.labels[0], 0);
  EXPECT_EQ(r.labels[1], 1);
  for (int i = 0; i < 300; ++i) {
    if (r.labels[i] >= 0) {
      EXPECT_EQ(r.labels[i], i % 2);
    }
  }
  EXPECT_EQ(r.cluster_sizes.size(), 2u);
}

TEST(Hdbscan, OneDenseBlobAndKeepLargest) {
  std::mt19937 rng(7);
  std::normal_distribution<float> g(0, 0.05f);
  std::vector<float> xyz;
  for (int i = 0; i < 500; ++i) xyz.insert(xyz.end(), {g(rng), g(rng), g(rng)});
  for (int b = 1; b <= 4; ++b)
    for (int i = 0; i < 30 * b; ++i) xyz.insert(xyz.end(), {5.f * b + g(rng), g(rng), g(rng)});
  const std::size_t n = xyz.size() / 3;
  HdbscanParams p;
  auto r = psa::preprocess::hdbscan(xyz.data(), n, p);
  EXPECT_EQ(r.num_clusters, 5);
  p.keep_largest = 2;
  r = psa::preprocess::hdbscan(xyz.data(), n, p);
  EXPECT_EQ(r.num_clusters, 2);
  EXPECT_GE(r.labels[0], 0);                 // the big blob survives
  EXPECT_GE(r.labels[n - 1], 0);             // the 120-point blob survives
  EXPECT_EQ(r.labels[500], -1);              // the 30-point blob is dropped
}

TEST(Hdbscan, NanRowRejectedWithIndex) {
  std::vector<float> xyz{0, 0, 0, 1, std::numeric_limits<float>::quiet_NaN(), 0};
  try {
    psa::preprocess::hdbscan(xyz.data(), 2, HdbscanParams{});
    FAIL();
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("point 1"), std::string::npos) << e.what();
  }
  psa::PointCloud c;
  c.push_back(0, 0, 0, 0);
  c.push_back(std::numeric_limits<float>::infinity(), 0, 0, 0);
  try {
    psa::preprocess::hdbscan(c, {0, 1}, HdbscanParams{});
    FAIL();
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("point 1 of the cloud"), std::string::npos) << e.what();
  }
  EXPECT_THROW(psa::preprocess::hdbscan(c, {0, 5}, HdbscanParams{}), psa::Error);
}

TEST(Hdbscan, InvalidParameters) {
  std::vector<float> xyz{0, 0, 0};
  HdbscanParams p;
  p.min_cluster_size = 1;
  EXPECT_THROW(psa::preprocess::hdbscan(xyz.data(), 1, p), psa::UsageError);
  p = {};
  p.cluster_selection_method = "best";
  EXPECT_THROW(psa::preprocess::hdbscan(xyz.data(), 1, p), psa::UsageError);
  p = {};
  p.cluster_selection_epsilon = -1;
  EXPECT_THROW(psa::preprocess::hdbscan(xyz.data(), 1, p), psa::UsageError);
}

TEST(Hdbscan, Deterministic) {
  const auto xyz = blobs(42, 3000, 0.05);
  const auto a = psa::preprocess::hdbscan(xyz.data(), 3000, HdbscanParams{});
  const auto b = psa::preprocess::hdbscan(xyz.data(), 3000, HdbscanParams{});
  EXPECT_EQ(a.labels, b.labels);
}

TEST(RandIndex, KnownValues) {
  using psa::preprocess::adjusted_rand_index;
  EXPECT_DOUBLE_EQ(adjusted_rand_index({0, 0, 1, 1}, {5, 5, 7, 7}), 1.0);
  // scikit-learn: adjusted_rand_score([0, 0, 1, 1], [0, 0, 1, 2]) = 0.5714285714285715
  EXPECT_NEAR(adjusted_rand_index({0, 0, 1, 1}, {0, 0, 1, 2}), 0.5714285714285715, 1e-12);
  // adjusted_rand_score([0, 0, 1, 2], [0, 0, 1, 1]) is symmetric
  EXPECT_NEAR(adjusted_rand_index({0, 0, 1, 2}, {0, 0, 1, 1}), 0.5714285714285715, 1e-12);
  // adjusted_rand_score([0, 0, 0, 0], [0, 1, 2, 3]) = 0.0
  EXPECT_NEAR(adjusted_rand_index({0, 0, 0, 0}, {0, 1, 2, 3}), 0.0, 1e-12);
}
