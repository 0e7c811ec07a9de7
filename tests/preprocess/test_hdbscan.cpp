#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "brute_force_hdbscan.hpp"
#include "psa/common/error.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/kdtree.hpp"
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
    p.simd = seed % 2 == 0;  // both code paths (the SIMD one where the CPU has it)
    const auto fast = psa::preprocess::hdbscan(xyz.data(), n, p);
    const auto ref = bf::hdbscan(xyz, p);
    ASSERT_EQ(fast.mst.size(), n - 1);
    ASSERT_TRUE(std::is_sorted(fast.mst.begin(), fast.mst.end(), [](const auto& l, const auto& r) {
      return l.weight < r.weight || (l.weight == r.weight && (l.a < r.a || (l.a == r.a && l.b < r.b)));
    })) << "seed " << seed << ": edges not in (weight, a, b) order";
    std::vector<double> w;
    for (const auto& e : fast.mst) w.push_back(e.weight);
    ASSERT_EQ(w, ref.mst_weights) << "seed " << seed << ": spanning tree weights differ (not minimal)";
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(fast.core_distance[i], ref.core[i]) << "seed " << seed << " point " << i;
    EXPECT_TRUE(bf::same_partition(fast.labels, ref.labels)) << "seed " << seed << " n " << n;
    ++checked;
  }
  EXPECT_EQ(checked, 25);
}

TEST(Hdbscan, MatchesBruteForceFarFromOriginAndAtTinyScale) {
  // 5 km from the origin float subtraction rounds: the kNN's float prefilter must never drop a true neighbour,
  // so core distances must still equal the double brute force bit for bit.
  // Seed 104 is the opposite extreme: a scene shrunk to 1e-15 m, where squared distances underflow floats.
  for (unsigned seed = 101; seed <= 104; ++seed) {
    auto xyz = blobs(seed, 500, seed == 102 ? 0.05 : 0.0);
    if (seed == 104) {
      for (auto& v : xyz) v *= 1e-15f;
    } else {
      for (std::size_t i = 0; i < xyz.size(); i += 3) xyz[i] += 5000.f, xyz[i + 1] -= 3000.f;
    }
    HdbscanParams p;
    p.min_cluster_size = 10;
    p.cluster_selection_epsilon = 0.1;
    const auto fast = psa::preprocess::hdbscan(xyz.data(), 500, p);
    const auto ref = bf::hdbscan(xyz, p);
    std::vector<double> w;
    for (const auto& e : fast.mst) w.push_back(e.weight);
    ASSERT_EQ(w, ref.mst_weights) << "seed " << seed;
    ASSERT_EQ(fast.core_distance, ref.core) << "seed " << seed;
    EXPECT_TRUE(bf::same_partition(fast.labels, ref.labels)) << "seed " << seed;
  }
}

TEST(Hdbscan, LabelsFromMstIgnoreEdgeOrder) {
  // labels_from_mst sorts unsorted input itself; the result must not depend on the order edges arrive in.
  const auto xyz = blobs(7, 1500, 0.05);
  HdbscanParams p;
  p.cluster_selection_epsilon = 0.2;
  const auto r = psa::preprocess::hdbscan(xyz.data(), 1500, p);
  auto shuffled = r.mst;
  std::mt19937 rng(3);
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  ASSERT_FALSE(std::is_sorted(shuffled.begin(), shuffled.end(),
                              [](const auto& a, const auto& b) { return a.weight < b.weight; }));
  EXPECT_EQ(psa::preprocess::labels_from_mst(shuffled, 1500, p), r.labels);
  ASSERT_GT(r.num_clusters, 1);
  shuffled.pop_back();  // not a spanning tree any more
  EXPECT_THROW(psa::preprocess::labels_from_mst(shuffled, 1500, p), psa::Error);
}

TEST(KdTree3, AllKnnMatchesSortingForEveryLeafSizeAndK) {
  // Slot 0 must hold the k-th distance and the k slots the k nearest (as a multiset of distances), also when k
  // exceeds the leaf size and when there are fewer points than k (the rest inf / UINT32_MAX).
  // Both kernels (the AVX-512 one only where the CPU has it), leaves larger than its 16 lanes included.
  using Kernel = psa::preprocess::KdTree3::KnnKernel;
  std::vector<Kernel> kernels{Kernel::portable};
  if (psa::preprocess::KdTree3::avx512_available()) kernels.push_back(Kernel::avx512);
  if (psa::preprocess::KdTree3::avx2_available()) kernels.push_back(Kernel::avx2);
  const auto xyz = blobs(11, 400, 0.05);
  for (const Kernel kernel : kernels)
  for (const std::uint32_t leaf : {1u, 4u, 16u, 64u}) {
    for (const std::uint32_t n : {5u, 400u}) {
      psa::preprocess::KdTree3 tree(xyz.data(), n, leaf);
      for (const int k : {1, 7, 21, 40}) {
        std::vector<double> d2;
        std::vector<std::uint32_t> ids;
        tree.all_knn(k, d2, ids, kernel);
        ASSERT_EQ(d2.size(), std::size_t{n} * k);
        std::vector<double> kth;  // the lean variant: the same ids, and slot 0's distance only
        std::vector<std::uint32_t> ids_lean;
        tree.all_knn_ids(k, kth, ids_lean, kernel);
        ASSERT_EQ(ids_lean, ids);
        ASSERT_EQ(kth.size(), std::size_t{n});
        for (std::uint32_t q = 0; q < n; ++q) ASSERT_EQ(kth[q], d2[std::size_t{q} * k]);
        for (std::uint32_t q = 0; q < n; ++q) {
          std::vector<double> all;
          for (std::uint32_t r = 0; r < n; ++r)
            all.push_back(psa::preprocess::squared_distance(tree.x()[q], tree.y()[q], tree.z()[q], tree.x()[r],
                                                            tree.y()[r], tree.z()[r]));
          std::sort(all.begin(), all.end());
          std::vector<double> got(d2.begin() + std::size_t{q} * k, d2.begin() + std::size_t{q + 1} * k);
          const std::size_t found = std::min<std::size_t>(k, n);
          if (found == std::size_t(k)) {
            ASSERT_EQ(got[0], all[k - 1]) << "kernel " << int(kernel) << " leaf " << leaf << " k " << k << " query " << q;
          }
          for (std::size_t j = 0; j < found; ++j) {  // each slot's id is at that slot's distance
            const std::uint32_t id = ids[std::size_t{q} * k + j];
            ASSERT_LT(id, n);
            ASSERT_EQ(got[j], psa::preprocess::squared_distance(tree.x()[q], tree.y()[q], tree.z()[q], tree.x()[id],
                                                                tree.y()[id], tree.z()[id]));
          }
          std::sort(got.begin(), got.end());
          for (std::size_t j = 0; j < std::size_t(k); ++j)
            ASSERT_EQ(got[j], j < found ? all[j] : std::numeric_limits<double>::infinity())
                << "kernel " << int(kernel) << " leaf " << leaf << " n " << n << " k " << k << " query " << q
                << " rank " << j;
        }
      }
    }
  }
}

TEST(KdTree3, SimdKernelsEqualPortableOnTiesDuplicatesAndExtremeScales) {
  // The SIMD kernels filter in float; their results must equal the portable kernel's bit for bit, including
  // where their per-query lists overflow with near-ties (many duplicates: the portable fallback answers those),
  // in a leaf of 3000 identical points (which cannot be split), at tiny scales (float underflow) and far from
  // the origin (large float rounding).
  using Kernel = psa::preprocess::KdTree3::KnnKernel;
  std::vector<Kernel> kernels;
  if (psa::preprocess::KdTree3::avx512_available()) kernels.push_back(Kernel::avx512);
  if (psa::preprocess::KdTree3::avx2_available()) kernels.push_back(Kernel::avx2);
  if (kernels.empty()) GTEST_SKIP() << "this CPU has neither AVX-512F nor AVX2";
  struct Case {
    const char* name;
    std::vector<float> xyz;
  };
  std::vector<Case> cases;
  cases.push_back({"grid 0.2 m (duplicates)", blobs(5, 3000, 0.2)});
  cases.push_back({"continuous", blobs(6, 3000, 0.0)});
  {
    auto xyz = blobs(7, 600, 0.0);  // every point 30 times: lists overflow with exact ties
    std::vector<float> rep;
    for (int r = 0; r < 30; ++r) rep.insert(rep.end(), xyz.begin(), xyz.end());
    cases.push_back({"30 copies", rep});
  }
  {
    auto xyz = blobs(12, 1000, 0.0);
    for (int r = 0; r < 3000; ++r) xyz.insert(xyz.end(), {1.5f, 2.5f, 0.5f});
    cases.push_back({"3000 identical points", xyz});
  }
  {
    auto xyz = blobs(8, 2000, 0.0);
    for (auto& v : xyz) v *= 1e-17f;  // squared distances ~1e-34: below the float floor
    cases.push_back({"tiny scale", xyz});
  }
  {
    auto xyz = blobs(9, 2000, 0.01);
    for (std::size_t i = 0; i < xyz.size(); i += 3) xyz[i] += 4.0e5f;  // 0.03 m float spacing
    cases.push_back({"far from origin", xyz});
  }
  for (const auto& c : cases) {
    const auto n = static_cast<std::uint32_t>(c.xyz.size() / 3);
    psa::preprocess::KdTree3 tree(c.xyz.data(), n, 16);
    for (const Kernel kernel : kernels)
    for (const int k : {1, 6, 21, 61}) {
      std::vector<double> d_ref, d_simd;
      std::vector<std::uint32_t> i_ref, i_simd;
      tree.all_knn(k, d_ref, i_ref, Kernel::portable);
      tree.all_knn(k, d_simd, i_simd, kernel);
      ASSERT_EQ(d_simd.size(), d_ref.size());
      for (std::uint32_t q = 0; q < n; ++q) {
        std::vector<double> a(d_ref.begin() + std::size_t{q} * k, d_ref.begin() + std::size_t{q + 1} * k);
        std::vector<double> b(d_simd.begin() + std::size_t{q} * k, d_simd.begin() + std::size_t{q + 1} * k);
        ASSERT_EQ(b[0], a[0]) << c.name << " kernel " << int(kernel) << " k " << k << " query " << q << ": k-th distance";
        std::sort(a.begin(), a.end()), std::sort(b.begin(), b.end());
        ASSERT_EQ(b, a) << c.name << " kernel " << int(kernel) << " k " << k << " query " << q;
      }
    }
  }
}

TEST(Hdbscan, ApproximateMstIsASpanningTreeNoLighterThanTheExactOne) {
  // The off-by-default mimic of the reference's approximate Boruvka: still a spanning tree (labels_from_mst
  // rejects anything else), never lighter than the exact MST, and exact mode is unaffected by it.
  const auto xyz = blobs(21, 1500, 0.0);
  HdbscanParams p;
  const auto exact = psa::preprocess::hdbscan(xyz.data(), 1500, p);
  p.approximate_mst = true;
  const auto approx = psa::preprocess::hdbscan(xyz.data(), 1500, p);
  ASSERT_EQ(approx.mst.size(), 1499u);
  double w_exact = 0, w_approx = 0;
  for (const auto& e : exact.mst) w_exact += e.weight;
  for (const auto& e : approx.mst) w_approx += e.weight;
  EXPECT_GE(w_approx, w_exact * (1 - 1e-12));
  EXPECT_EQ(psa::preprocess::labels_from_mst(approx.mst, 1500, p), approx.labels);
  EXPECT_EQ(approx.core_distance, exact.core_distance);
  p.approximate_mst = false;
  EXPECT_EQ(psa::preprocess::hdbscan(xyz.data(), 1500, p).labels, exact.labels);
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
