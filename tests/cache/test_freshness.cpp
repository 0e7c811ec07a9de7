// Stale-cache detection: source identity, point count, parameters and the upstream cache.
#include <gtest/gtest.h>

#include <filesystem>

#include "cache_test_util.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/error.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::cache;
using psa::test::contains;
using psa::test::error_of;

namespace {

struct FreshnessFixture : ::testing::Test {
  psa::test::TempDir dir;
  fs::path frame = psa::test::write_frame(dir / "frame.bin", 12);
  fs::path clusters = dir / "frame.clu";
  fs::path boxes = dir / "frame.box";
  std::uint64_t params = hash_params("eps: 0.25");
  CacheHeader cluster_header;

  void SetUp() override {
    cluster_header = write_cluster_cache(clusters, psa::test::sample_labels(12), psa::test::provenance_for(frame));
    Provenance p = psa::test::provenance_for(frame);
    p.dependency_hash = content_id(cluster_header);
    write_box_cache(boxes, 12, std::vector<BoxRecord>(2), p);
  }
};
}  // namespace

TEST_F(FreshnessFixture, SourceMatchesUntilTheFrameChanges) {
  EXPECT_NO_THROW(verify_source(clusters, frame));
  const psa::FileIdentity before = psa::file_identity(frame);
  psa::test::write_frame(frame, 12, 0.5f);  // same size, other content
  const std::string e = error_of([&] { verify_source(clusters, frame); });
  EXPECT_TRUE(contains(e, "stale: source frame changed")) << e;
  EXPECT_TRUE(contains(e, "hash " + psa::to_hex(before.hash))) << e;
  EXPECT_TRUE(contains(e, frame.string())) << e;
  EXPECT_TRUE(contains(e, clusters.string() + ": ")) << "context names the cache: " << e;
}

TEST_F(FreshnessFixture, PointCountMismatchCarriesBothNumbers) {
  const CacheHeader h = read_cache_header(clusters);
  EXPECT_NO_THROW(check_point_count(h, 12));
  const std::string e = error_of([&] { check_point_count(h, 11, clusters); });
  EXPECT_TRUE(contains(e, "point count 12 does not match source frame's 11")) << e;
}

TEST_F(FreshnessFixture, UpToDateWhenNothingChanged) {
  const Freshness f = is_up_to_date(clusters, frame, params);
  EXPECT_TRUE(f) << f.reason;
  EXPECT_TRUE(f.reason.empty());
  EXPECT_TRUE(is_up_to_date(boxes, frame, params, content_id(read_cache_header(clusters))));
  // Without a dependency to compare, a box cache is judged on source and parameters alone.
  EXPECT_TRUE(is_up_to_date(boxes, psa::file_identity(frame), params));
}

TEST_F(FreshnessFixture, StaleWhenParametersChange) {
  const Freshness f = is_up_to_date(clusters, frame, hash_params("eps: 0.3"));
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "stale: parameters changed")) << f.reason;
}

TEST_F(FreshnessFixture, StaleWhenSourceChanges) {
  psa::test::write_frame(frame, 13);
  const Freshness f = is_up_to_date(clusters, frame, params);
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "stale: source frame changed (cache made from 192 bytes")) << f.reason;
}

TEST_F(FreshnessFixture, ReclusteringMakesBoxesStale) {
  std::vector<std::int32_t> relabelled = psa::test::sample_labels(12);
  relabelled[3] = kNoiseLabel;
  const CacheHeader reclustered = write_cluster_cache(clusters, relabelled, psa::test::provenance_for(frame));
  EXPECT_NE(content_id(reclustered), content_id(cluster_header));
  const Freshness f = is_up_to_date(boxes, frame, params, content_id(reclustered));
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "made from a different upstream cache")) << f.reason;
}

TEST_F(FreshnessFixture, RewritingIdenticalClustersKeepsBoxesFresh) {
  const CacheHeader again =
      write_cluster_cache(clusters, psa::test::sample_labels(12), psa::test::provenance_for(frame));
  EXPECT_EQ(content_id(again), content_id(cluster_header));
  EXPECT_TRUE(is_up_to_date(boxes, frame, params, content_id(again)));
}

TEST_F(FreshnessFixture, MissingDependencyIsStale) {
  const Freshness f = is_up_to_date(clusters, frame, params, 42);
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "records no upstream cache")) << f.reason;
}

TEST_F(FreshnessFixture, MissingOrCorruptCacheIsNotUpToDateAndDoesNotThrow) {
  Freshness f = is_up_to_date(dir / "absent.clu", frame, params);
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "missing")) << f.reason;

  psa::test::truncate_file(clusters, 50);
  f = is_up_to_date(clusters, frame, params);
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "unreadable: ")) << f.reason;
  EXPECT_TRUE(contains(f.reason, "truncated")) << f.reason;

  psa::test::write_bytes(clusters, "garbage that is not a cache at all, but long enough to have a magic");
  f = is_up_to_date(clusters, frame, params);
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "bad magic")) << f.reason;

  f = is_up_to_date(dir.path(), frame, params);  // a directory where the cache should be
  EXPECT_FALSE(f);
  EXPECT_FALSE(f.reason.empty());
}

TEST_F(FreshnessFixture, TruncatedPayloadIsNotUpToDate) {
  // The header-only check compares the file size with header + payload, so a cut-short write is caught.
  psa::test::truncate_file(clusters, fs::file_size(clusters) - 4);
  const Freshness f = is_up_to_date(clusters, frame, params);
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "truncated: header says payload")) << f.reason;
}

TEST_F(FreshnessFixture, HeaderOnlyCheckDoesNotReadThePayload) {
  // Documented trade-off: a payload bit flip is found by the full readers, not by the resume check.
  psa::test::flip_byte(clusters, fs::file_size(clusters) - 1);
  EXPECT_TRUE(is_up_to_date(clusters, frame, params));
  EXPECT_THROW(read_cluster_cache(clusters), psa::Error);
}

TEST_F(FreshnessFixture, UnreadableSourceIsNotUpToDate) {
  const Freshness f = is_up_to_date(clusters, dir / "no_such_frame.bin", params);
  EXPECT_FALSE(f);
  EXPECT_TRUE(contains(f.reason, "source unreadable")) << f.reason;
}
