// Cluster cache: labels and counts round trip; bad labels are refused; inconsistent payloads are caught.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include "cache_test_util.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/cache/labels_i32.hpp"
#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::cache;
using psa::test::contains;
using psa::test::error_of;

namespace {
// Byte offset of label i in a cache written with `clusters` clusters.
std::size_t label_offset(const CacheHeader& h, std::size_t clusters, std::size_t i) {
  return h.header_size + 32 + clusters * 8 + i * 4;
}
}  // namespace

TEST(ClusterCache, CountsLabels) {
  std::vector<std::uint64_t> sizes;
  const ClusterCounts c = count_cluster_labels(std::vector<std::int32_t>{-2, -2, -1, 0, 3, 3, 3}, &sizes);
  EXPECT_EQ(c.ground, 2u);
  EXPECT_EQ(c.noise, 1u);
  EXPECT_EQ(c.clustered, 4u);
  EXPECT_EQ(c.clusters, 4u);  // ids 0..3, ids 1 and 2 empty
  EXPECT_EQ(sizes, (std::vector<std::uint64_t>{1, 0, 0, 3}));
}

TEST(ClusterCache, InvalidLabelIsNamed) {
  const std::string e = error_of([] { count_cluster_labels(std::vector<std::int32_t>{0, -1, -3}); });
  EXPECT_TRUE(contains(e, "label -3 at point 2 is invalid")) << e;
}

TEST(ClusterCache, ClusterIdBeyondPointCountIsRefused) {
  const std::string e = error_of([] { count_cluster_labels(std::vector<std::int32_t>{0, 2147483647, 1}); });
  EXPECT_TRUE(contains(e, "cluster id 2147483647 at point 1 is not below the point count 3")) << e;
  EXPECT_NO_THROW(count_cluster_labels(std::vector<std::int32_t>{2, -2, -1}));  // ids up to N - 1 are fine
}

TEST(ClusterCache, RoundTripsLabelsCountsAndSizes) {
  psa::test::TempDir d;
  const fs::path frame = psa::test::write_frame(d / "f.bin", 23);
  const std::vector<std::int32_t> labels = psa::test::sample_labels(23);
  const CacheHeader w = write_cluster_cache(d / "f.clu", labels, psa::test::provenance_for(frame));
  const ClusterCache c = read_cluster_cache(d / "f.clu");
  EXPECT_EQ(c.labels, labels);
  EXPECT_EQ(c.header.point_count, 23u);
  EXPECT_EQ(c.header.record_count, 3u);
  EXPECT_EQ(c.counts.ground, 5u);  // i % 5 == 0 for i = 0, 5, 10, 15, 20
  EXPECT_EQ(c.counts.noise, 5u);
  EXPECT_EQ(c.counts.clustered, 13u);
  EXPECT_EQ(c.cluster_sizes, (std::vector<std::uint64_t>{5, 4, 4}));
  EXPECT_EQ(c.header.header_checksum, w.header_checksum);
  EXPECT_EQ(c.header.payload_size, 32u + 3 * 8 + 23 * 4);
}

TEST(ClusterCache, EmptyFrameRoundTrips) {
  psa::test::TempDir d;
  const fs::path frame = psa::test::write_frame(d / "empty.bin", 0);
  write_cluster_cache(d / "empty.clu", std::vector<std::int32_t>{}, psa::test::provenance_for(frame));
  const ClusterCache c = read_cluster_cache(d / "empty.clu");
  EXPECT_TRUE(c.labels.empty());
  EXPECT_EQ(c.counts.clusters, 0u);
  EXPECT_EQ(c.counts.ground + c.counts.noise + c.counts.clustered, 0u);
  EXPECT_EQ(c.header.payload_size, 32u);
  EXPECT_EQ(c.header.provenance.source.size, 0u);
  EXPECT_NO_THROW(verify_source(c.header, frame));
  EXPECT_NO_THROW(check_point_count(c.header, 0));
}

TEST(ClusterCache, OnePointOfEachKindRoundTrips) {
  psa::test::TempDir d;
  for (std::int32_t label : {kGroundLabel, kNoiseLabel, 0}) {
    SCOPED_TRACE("label " + std::to_string(label));
    write_cluster_cache(d / "one.clu", std::vector<std::int32_t>{label}, {});
    const ClusterCache c = read_cluster_cache(d / "one.clu");
    ASSERT_EQ(c.labels.size(), 1u);
    EXPECT_EQ(c.labels[0], label);
    EXPECT_EQ(c.counts.clusters, label >= 0 ? static_cast<std::uint64_t>(label) + 1 : 0u);
  }
}

TEST(ClusterCache, InvalidLabelIsRefusedAndLeavesOldCache) {
  psa::test::TempDir d;
  const fs::path path = d / "f.clu";
  write_cluster_cache(path, std::vector<std::int32_t>{0, 1}, {});
  const std::string before = psa::test::read_bytes(path);
  const std::string e = error_of([&] { write_cluster_cache(path, std::vector<std::int32_t>{0, -7}, {}); });
  EXPECT_TRUE(contains(e, "label -7 at point 1")) << e;
  EXPECT_TRUE(contains(e, path.string())) << e;
  EXPECT_EQ(psa::test::read_bytes(path), before);
  EXPECT_TRUE(psa::test::temp_files_in(d.path()).empty());
}

TEST(ClusterCache, FailedWriteLeavesNoFileAndNoTemporary) {
  psa::test::TempDir d;
  psa::test::write_bytes(d / "not_a_dir", "x");
  const fs::path target = d / "not_a_dir" / "f.clu";
  EXPECT_THROW(write_cluster_cache(target, psa::test::sample_labels(8), {}), psa::Error);
  EXPECT_FALSE(fs::exists(target));
  EXPECT_TRUE(psa::test::temp_files_in(d.path()).empty());
  EXPECT_EQ(std::distance(fs::directory_iterator(d.path()), fs::directory_iterator{}), 1);

  // The temporary is written in full, then the rename onto a directory fails: it must be removed.
  fs::create_directory(d / "occupied.clu");
  EXPECT_THROW(write_cluster_cache(d / "occupied.clu", psa::test::sample_labels(8), {}), psa::Error);
  EXPECT_TRUE(fs::is_directory(d / "occupied.clu"));
  EXPECT_TRUE(psa::test::temp_files_in(d.path()).empty());
}

TEST(ClusterCache, LabelOutsideDeclaredClustersIsCaught) {
  psa::test::TempDir d;
  const fs::path path = d / "f.clu";
  const CacheHeader h = write_cluster_cache(path, psa::test::sample_labels(10), {});
  psa::test::overwrite_u32(path, label_offset(h, 3, 4), 9);  // a cluster-2 point now claims cluster 9
  psa::test::reseal(path);
  const std::string e = error_of([&] { read_cluster_cache(path); });
  EXPECT_TRUE(contains(e, "label 9 is outside the 3 clusters")) << e;
}

TEST(ClusterCache, CountsThatDisagreeWithLabelsAreCaught) {
  psa::test::TempDir d;
  const fs::path path = d / "f.clu";
  const CacheHeader h = write_cluster_cache(path, psa::test::sample_labels(10), {});
  psa::test::overwrite_u32(path, label_offset(h, 3, 0), static_cast<std::uint32_t>(kNoiseLabel));  // ground -> noise
  psa::test::reseal(path);
  const std::string e = error_of([&] { read_cluster_cache(path); });
  EXPECT_TRUE(contains(e, "counts inconsistent: payload says 2 ground points, the labels have 1")) << e;
}

TEST(ClusterCache, ClusterSizeThatDisagreesIsCaught) {
  psa::test::TempDir d;
  const fs::path path = d / "f.clu";
  const CacheHeader h = write_cluster_cache(path, psa::test::sample_labels(10), {});
  psa::test::overwrite_u64(path, h.header_size + 32 + 8, 77);  // size of cluster 1
  psa::test::reseal(path);
  const std::string e = error_of([&] { read_cluster_cache(path); });
  EXPECT_TRUE(contains(e, "cluster 1 has 77 points, the labels have 2")) << e;
}

TEST(ClusterCache, PayloadSizeThatDisagreesWithCountsIsCaught) {
  psa::test::TempDir d;
  const fs::path path = d / "f.clu";
  write_cluster_cache(path, psa::test::sample_labels(10), {});
  psa::test::overwrite_u64(path, 16, 11);  // header point count 10 -> 11
  psa::test::reseal(path);
  const std::string e = error_of([&] { read_cluster_cache(path); });
  EXPECT_TRUE(contains(e, "does not match 11 points and 3 clusters")) << e;
}

TEST(ClusterCache, RealFrameWithOracleLabels) {
  PSA_REQUIRE_REAL_FRAME(frame, "semkitti_00_000000.bin");
  const fs::path oracle = *psa::test::shared_dir() / "reference/oracle/semkitti_00_000000.hdbscan_eps0.25.i32";
  if (!fs::exists(oracle)) GTEST_SKIP() << "oracle labels " << oracle << " not found";
  const std::vector<std::int32_t> labels = read_i32_file(oracle);
  const std::size_t points = psa::data::read_kitti_bin(frame).size();
  ASSERT_EQ(labels.size(), points);

  psa::test::TempDir d;
  Provenance p;
  p.source = psa::file_identity(frame);
  p.params_hash = hash_params("min_cluster_size: 20\neps: 0.25\n");
  const auto t0 = std::chrono::steady_clock::now();
  write_cluster_cache(d / "real.clu", labels, p);
  const auto t1 = std::chrono::steady_clock::now();
  const ClusterCache c = read_cluster_cache(d / "real.clu");
  const auto t2 = std::chrono::steady_clock::now();
  const Freshness fresh = is_up_to_date(d / "real.clu", frame, p.params_hash);
  const auto t3 = std::chrono::steady_clock::now();
  EXPECT_TRUE(fresh) << fresh.reason;
  EXPECT_EQ(c.labels, labels);
  EXPECT_EQ(c.counts.ground + c.counts.noise + c.counts.clustered, points);
  EXPECT_GT(c.counts.clusters, 10u);
  EXPECT_NO_THROW(verify_source(c.header, frame, d / "real.clu"));
  EXPECT_NO_THROW(check_point_count(c.header, points));
  std::printf("real frame %zu points, %llu clusters: cache %llu bytes, write %.2f ms, verified read %.2f ms, "
              "is_up_to_date %.2f ms\n",
              points, static_cast<unsigned long long>(c.counts.clusters),
              static_cast<unsigned long long>(fs::file_size(d / "real.clu")),
              std::chrono::duration<double, std::milli>(t1 - t0).count(),
              std::chrono::duration<double, std::milli>(t2 - t1).count(),
              std::chrono::duration<double, std::milli>(t3 - t2).count());
}
