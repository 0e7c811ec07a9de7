// Coordinate keys, the CPU hash, the coordinate manager (levels, caching) and kernel maps: both builders
// against each other and against a brute-force map; the raw sparse-tensor constructor's checks.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <set>
#include <tuple>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/coordinate_manager.hpp"
#include "psa/trainer/sparse_tensor.hpp"
#include "test_support.hpp"
#include "trainer_test_util.hpp"

namespace psa::trainer {
namespace {

using Row = std::array<std::int64_t, 4>;

std::vector<Row> rows_of(const at::Tensor& coordinates) {
  const at::Tensor c = coordinates.to(at::kLong).contiguous();
  std::vector<Row> rows(static_cast<std::size_t>(c.size(0)));
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int k = 0; k < 4; ++k) rows[i][static_cast<std::size_t>(k)] = c.data_ptr<std::int64_t>()[i * 4 + static_cast<std::size_t>(k)];
  return rows;
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// (offset, in row, out row) triples by brute force over std::map lookups.
std::set<std::tuple<std::int64_t, std::int64_t, std::int64_t>> brute_force_map(const std::vector<Row>& in, const std::vector<Row>& out, int kernel,
                                                                               int scale, int dilation) {
  std::map<Row, std::int64_t> where;
  for (std::size_t i = 0; i < in.size(); ++i) where[in[i]] = static_cast<std::int64_t>(i);
  const auto offsets = kernel_offsets(kernel, dilation, scale == 1);
  std::set<std::tuple<std::int64_t, std::int64_t, std::int64_t>> pairs;
  for (std::size_t o = 0; o < out.size(); ++o)
    for (std::size_t k = 0; k < offsets.size(); ++k) {
      const Row q = {out[o][0], scale * out[o][1] + offsets[k][0], scale * out[o][2] + offsets[k][1], scale * out[o][3] + offsets[k][2]};
      if (auto it = where.find(q); it != where.end()) pairs.emplace(static_cast<std::int64_t>(k), it->second, static_cast<std::int64_t>(o));
    }
  return pairs;
}

std::set<std::tuple<std::int64_t, std::int64_t, std::int64_t>> triples_of(const KernelMap& m, bool by_input = false) {
  std::set<std::tuple<std::int64_t, std::int64_t, std::int64_t>> pairs;
  const at::Tensor in = (by_input ? m.in_index_by_in : m.in_index).contiguous(), out = (by_input ? m.out_index_by_in : m.out_index).contiguous();
  for (std::int64_t k = 0; k < m.kernel_volume; ++k)
    for (std::int64_t p = m.offset_begin[static_cast<std::size_t>(k)]; p < m.offset_begin[static_cast<std::size_t>(k + 1)]; ++p)
      pairs.emplace(k, in.data_ptr<std::int64_t>()[p], out.data_ptr<std::int64_t>()[p]);
  return pairs;
}

TEST(CoordinateKey, RoundTripsAndPreservesOrderFarFromTheOrigin) {
  CoordinateBounds b;
  const std::int32_t lo[4] = {0, -2000000000, 1999999000, -5}, hi[4] = {3, -1999999000, 2000000000, 70};
  b.include(lo);
  b.include(hi);
  const KeyPacking p(b);
  EXPECT_LE(p.total_bits(), 62);
  std::mt19937 rng(1);
  std::vector<std::pair<std::int64_t, Row>> keyed;
  for (int i = 0; i < 200; ++i) {
    std::int64_t c[4];
    for (int k = 0; k < 4; ++k) c[k] = lo[k] + static_cast<std::int64_t>(rng() % static_cast<std::uint32_t>(hi[k] - lo[k] + 1));
    ASSERT_TRUE(p.contains(c));
    std::int32_t back[4];
    p.unpack(p.pack(c), back);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(back[k], c[k]);
    keyed.push_back({p.pack(c), {c[0], c[1], c[2], c[3]}});
  }
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t i = 1; i < keyed.size(); ++i) EXPECT_LE(keyed[i - 1].second, keyed[i].second);
  const std::int64_t outside[4] = {0, -2000000001, 1999999000, 0};
  EXPECT_FALSE(p.contains(outside));
}

TEST(CoordinateKey, SpansBeyondSixtyTwoBitsAreRejected) {
  CoordinateBounds b;
  const std::int32_t lo[4] = {0, INT32_MIN, INT32_MIN, 0}, hi[4] = {0, INT32_MAX, INT32_MAX, 1000};
  b.include(lo);
  b.include(hi);
  try {
    KeyPacking p(b);
    FAIL() << "expected a span error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("4294967296"), std::string::npos) << e.what();
  }
}

TEST(CoordinateHash, InsertFindAndDuplicates) {
  CoordinateHash h(3);
  EXPECT_EQ(h.find(5), -1);
  EXPECT_EQ(h.insert(5, 0), -1);
  EXPECT_EQ(h.insert(1ll << 40, 1), -1);
  EXPECT_EQ(h.insert(5, 2), 0);  // already there: the first row is kept and returned
  EXPECT_EQ(h.find(5), 0);
  EXPECT_EQ(h.find(1ll << 40), 1);
  EXPECT_EQ(h.find(6), -1);
  EXPECT_EQ(h.size(), 2);
  CoordinateHash empty(0);
  EXPECT_EQ(empty.find(0), -1);
}

TEST(SparseTensor, RawConstructorChecks) {
  const at::Tensor coords = at::tensor({0, 1, 2, 3, 0, 1, 2, 4, 1, 1, 2, 3}, at::kInt).view({3, 4});
  const SparseTensor ok(coords, at::randn({3, 5}));
  EXPECT_EQ(ok.rows(), 3);
  EXPECT_EQ(ok.channels(), 5);
  EXPECT_EQ(ok.batch_size(), 2);
  try {
    SparseTensor bad(coords, at::randn({2, 5}));
    FAIL() << "expected a row-count error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("2 rows"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("3"), std::string::npos) << e.what();
  }
  for (KernelMapMethod method : {KernelMapMethod::cpu_hash, KernelMapMethod::sorted_search}) {
    const at::Tensor dup = at::tensor({0, 1, 2, 3, 0, -7, 8, 9, 0, 1, 2, 3}, at::kInt).view({3, 4});
    try {
      SparseTensor bad(dup, at::randn({3, 1}), EngineOptions{method});
      FAIL() << "expected a duplicate error";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("duplicate coordinate (0, 1, 2, 3)"), std::string::npos) << m;
      EXPECT_NE(m.find("rows 0 and 2"), std::string::npos) << m;
    }
  }
  EXPECT_THROW(SparseTensor(at::tensor({-1, 0, 0, 0}, at::kInt).view({1, 4}), at::randn({1, 1})), Error);  // negative batch
  EXPECT_THROW(SparseTensor(at::zeros({3, 3}, at::kInt), at::randn({3, 1})), Error);                      // 3 columns
  EXPECT_THROW(SparseTensor(at::zeros({1, 4}, at::kFloat), at::randn({1, 1})), Error);                    // not integers
  EXPECT_THROW(SparseTensor(at::tensor(std::vector<std::int64_t>{0, 1ll << 40, 0, 0}, at::kLong).view({1, 4}), at::randn({1, 1})), Error);  // beyond int32
  EXPECT_THROW(SparseTensor(coords, at::randn({3})), Error);                                              // 1-D features
  EXPECT_THROW(ok.with_features(at::randn({4, 5})), Error);

  const SparseTensor empty(at::zeros({0, 4}, at::kInt), at::zeros({0, 2}));
  EXPECT_EQ(empty.rows(), 0);
  EXPECT_EQ(empty.batch_size(), 0);
  EXPECT_EQ(empty.manager()->rows(4), 0);
}

TEST(CoordinateManager, CoarserLevelsAreFlooredUniqueAndSorted) {
  const at::Tensor coords = test_util::random_coordinates(2, 9, 0.3, {-1000001, 17, -4}, 3);
  CoordinateManager m(coords);
  for (int stride : {2, 4, 8, 3}) {
    std::set<Row> expected;
    for (const Row& r : rows_of(coords)) expected.insert({r[0], floor_div(r[1], stride), floor_div(r[2], stride), floor_div(r[3], stride)});
    const std::vector<Row> got = rows_of(m.coordinates(stride));
    EXPECT_EQ(got, std::vector<Row>(expected.begin(), expected.end())) << "stride " << stride;
  }
  EXPECT_TRUE(m.has_stride(8));
  EXPECT_FALSE(m.has_stride(16));
  EXPECT_THROW(m.coordinates(0), UsageError);
}

TEST(CoordinateManager, KernelMapsAreBuiltOncePerKey) {
  CoordinateManager m(test_util::random_coordinates(1, 6, 0.4, {0, 0, 0}, 4));
  const auto a = m.kernel_map({1, 1, 3, 1});
  EXPECT_EQ(m.kernel_map({1, 1, 3, 1}), a);
  EXPECT_EQ(m.kernel_maps_built(), 1);
  (void)m.kernel_map({1, 1, 3, 2});
  (void)m.kernel_map({1, 2, 2, 1});
  (void)m.kernel_map({1, 2, 2, 1});
  EXPECT_EQ(m.kernel_maps_built(), 3);
  EXPECT_THROW(m.kernel_map({2, 1, 2, 1}), UsageError);
  EXPECT_THROW(m.kernel_map({1, 1, 2, 1}), UsageError);
}

TEST(KernelMap, BothBuildersMatchBruteForce) {
  std::uint64_t seed = 10;
  for (const auto& [kernel, stride, dilation] : std::vector<std::array<int, 3>>{{3, 1, 1}, {3, 1, 2}, {5, 1, 1}, {1, 1, 1}, {2, 2, 1}, {3, 2, 1}, {2, 3, 2}}) {
    const at::Tensor coords = test_util::random_coordinates(2, 8, 0.3, {-37, 1000000, -1}, seed++);
    CoordinateManager hash_m(coords, EngineOptions{KernelMapMethod::cpu_hash});
    CoordinateManager sort_m(coords, EngineOptions{KernelMapMethod::sorted_search});
    const KernelMapKey key{1, stride, kernel, dilation};
    const auto h = hash_m.kernel_map(key), s = sort_m.kernel_map(key);
    SCOPED_TRACE("k" + std::to_string(kernel) + " s" + std::to_string(stride) + " d" + std::to_string(dilation));
    EXPECT_EQ(h->offset_begin, s->offset_begin);
    EXPECT_TRUE(h->in_index.equal(s->in_index));
    EXPECT_TRUE(h->out_index.equal(s->out_index));
    EXPECT_EQ(h->identity_offset, stride == 1 ? h->kernel_volume / 2 : -1);
    EXPECT_EQ(triples_of(*h), brute_force_map(rows_of(coords), rows_of(hash_m.coordinates(stride)), kernel, stride, dilation));
    EXPECT_TRUE(h->in_index_by_in.equal(s->in_index_by_in));
    EXPECT_TRUE(h->out_index_by_in.equal(s->out_index_by_in));
    EXPECT_EQ(triples_of(*h, true), triples_of(*h));
    // What the parallel kernels rely on: within an offset the written side is strictly ascending (so no row
    // repeats and a thread finds its rows by binary search), in both orders.
    for (std::int64_t k = 0; k < h->kernel_volume; ++k) {
      const std::int64_t b = h->offset_begin[static_cast<std::size_t>(k)], e = h->offset_begin[static_cast<std::size_t>(k + 1)];
      if (e - b < 2) continue;
      const at::Tensor out = h->out_index.slice(0, b, e), in = h->in_index_by_in.slice(0, b, e);
      EXPECT_TRUE(out.slice(0, 1).gt(out.slice(0, 0, e - b - 1)).all().item<bool>()) << "offset " << k;
      EXPECT_TRUE(in.slice(0, 1).gt(in.slice(0, 0, e - b - 1)).all().item<bool>()) << "offset " << k;
    }
  }
}

TEST(KernelMap, IsolatedAndEmptySets) {
  // Voxels three apart have no 3^3 neighbours: only the centre tap remains.
  const at::Tensor sparse = at::tensor({0, 0, 0, 0, 0, 3, 0, 0, 0, 0, 3, 0}, at::kInt).view({3, 4});
  CoordinateManager m(sparse);
  const auto map = m.kernel_map({1, 1, 3, 1});
  EXPECT_EQ(map->pairs(), 3);
  EXPECT_EQ(map->pairs_at(13), 3);
  EXPECT_EQ(m.kernel_map({1, 1, 3, 3})->pairs(), 9);  // at dilation 3 every voxel reaches the other two
  for (KernelMapMethod method : {KernelMapMethod::cpu_hash, KernelMapMethod::sorted_search}) {
    CoordinateManager e(at::zeros({0, 4}, at::kInt), EngineOptions{method});
    EXPECT_EQ(e.kernel_map({1, 1, 3, 1})->pairs(), 0);
    EXPECT_EQ(e.kernel_map({1, 2, 2, 1})->pairs(), 0);
  }
}

TEST(KernelMap, RealKittiScanBuildersAgree) {
  PSA_REQUIRE_REAL_FRAME(path, "kitti_obj_000008_fov.bin");
  const std::string bytes = read_file(path);
  std::vector<std::int32_t> rows;
  std::set<std::array<std::int32_t, 3>> seen;
  for (std::size_t i = 0; i + 16 <= bytes.size(); i += 16) {
    float p[4];
    std::memcpy(p, bytes.data() + i, 16);
    const std::array<std::int32_t, 3> v = {static_cast<std::int32_t>(std::floor(p[0] / 0.1f)), static_cast<std::int32_t>(std::floor(p[1] / 0.1f)),
                                           static_cast<std::int32_t>(std::floor(p[2] / 0.1f))};
    if (seen.insert(v).second) rows.insert(rows.end(), {0, v[0], v[1], v[2]});
  }
  const at::Tensor coords = at::from_blob(rows.data(), {static_cast<std::int64_t>(rows.size() / 4), 4}, at::kInt).clone();
  CoordinateManager h(coords, EngineOptions{KernelMapMethod::cpu_hash}), s(coords, EngineOptions{KernelMapMethod::sorted_search});
  for (const KernelMapKey key : {KernelMapKey{1, 1, 3, 1}, KernelMapKey{1, 2, 2, 1}, KernelMapKey{2, 2, 3, 1}}) {
    const auto a = h.kernel_map(key), b = s.kernel_map(key);
    EXPECT_GT(a->pairs(), a->out_rows);
    EXPECT_EQ(a->offset_begin, b->offset_begin);
    EXPECT_TRUE(a->in_index.equal(b->in_index));
    EXPECT_TRUE(a->out_index.equal(b->out_index));
  }
}

}  // namespace
}  // namespace psa::trainer
