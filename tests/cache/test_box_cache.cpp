// Box cache: records with open-ended tags round trip exactly; invalid records are refused; corrupt string
// references are caught.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "cache_test_util.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/error.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::cache;
using psa::test::contains;
using psa::test::error_of;

namespace {

std::vector<BoxRecord> sample_boxes() {
  std::vector<BoxRecord> boxes(4);
  boxes[0].cluster = 0;
  boxes[0].box = {3.9703, 2.7167, -0.9451, 3.23, 1.57, 1.6, -0.2808};
  boxes[0].points = 1325;
  boxes[0].method = "lshape-closeness";
  boxes[1].cluster = 1;
  boxes[1].box = {0.1, 0.2, 0.3, 0.2, 0.3, 0.5, 1e-300};
  boxes[1].points = 12;
  boxes[1].tag = "vol_too_small";
  boxes[1].reason = "volume 0.03 m\xc2\xb3 < 0.1";  // UTF-8 survives
  boxes[1].method = "lshape-closeness";
  boxes[2].cluster = 7;
  boxes[2].points = 3;
  boxes[2].tag = "too_few_pts";
  boxes[2].reason = "3 points < 10";  // rejected before fitting: zero box, no method
  boxes[3].cluster = 2147483647;
  boxes[3].box = {-33.489, 7.2211, 0.5016, 4.08, 1.63, 1.7, -3.14159};
  boxes[3].points = 55;
  boxes[3].tag = "a_tag_added_by_a_later_stage";
  boxes[3].method = "pca";
  return boxes;
}

void expect_same(const BoxRecord& a, const BoxRecord& b) {
  EXPECT_EQ(a.cluster, b.cluster);
  EXPECT_EQ(a.box.cx, b.box.cx);
  EXPECT_EQ(a.box.cy, b.box.cy);
  EXPECT_EQ(a.box.cz, b.box.cz);
  EXPECT_EQ(a.box.l, b.box.l);
  EXPECT_EQ(a.box.w, b.box.w);
  EXPECT_EQ(a.box.h, b.box.h);
  EXPECT_EQ(a.box.yaw, b.box.yaw);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.tag, b.tag);
  EXPECT_EQ(a.reason, b.reason);
  EXPECT_EQ(a.method, b.method);
}
}  // namespace

TEST(BoxCache, RoundTripsEveryFieldExactly) {
  psa::test::TempDir d;
  const fs::path frame = psa::test::write_frame(d / "f.bin", 30);
  const CacheHeader clusters = write_cluster_cache(d / "f.clu", psa::test::sample_labels(30), {});
  Provenance p = psa::test::provenance_for(frame, "fit: closeness");
  p.dependency_hash = content_id(clusters);
  const std::vector<BoxRecord> boxes = sample_boxes();
  write_box_cache(d / "f.box", 30, boxes, p);

  const BoxCache c = read_box_cache(d / "f.box");
  EXPECT_EQ(c.header.kind, CacheKind::box);
  EXPECT_EQ(c.header.point_count, 30u);
  EXPECT_EQ(c.header.record_count, boxes.size());
  ASSERT_TRUE(c.header.provenance.dependency_hash.has_value());
  EXPECT_EQ(*c.header.provenance.dependency_hash, clusters.header_checksum);
  ASSERT_EQ(c.boxes.size(), boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    SCOPED_TRACE("box " + std::to_string(i));
    expect_same(c.boxes[i], boxes[i]);
  }
  EXPECT_TRUE(c.boxes[0].accepted());
  EXPECT_FALSE(c.boxes[1].accepted());
}

TEST(BoxCache, RepeatedStringsAreStoredOnce) {
  psa::test::TempDir d;
  std::vector<BoxRecord> boxes(50);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    boxes[i].cluster = static_cast<std::int32_t>(i);
    boxes[i].method = "lshape-closeness";
  }
  const CacheHeader h = write_box_cache(d / "f.box", 100, boxes, {});
  EXPECT_EQ(h.payload_size, 50u * 96 + std::string("accepted").size() + std::string("lshape-closeness").size());
  EXPECT_EQ(read_box_cache(d / "f.box").boxes.back().method, "lshape-closeness");
}

TEST(BoxCache, ZeroBoxesRoundTrip) {
  psa::test::TempDir d;
  write_box_cache(d / "none.box", 0, std::vector<BoxRecord>{}, {});
  const BoxCache c = read_box_cache(d / "none.box");
  EXPECT_TRUE(c.boxes.empty());
  EXPECT_EQ(c.header.payload_size, 0u);
  EXPECT_EQ(c.header.point_count, 0u);
}

TEST(BoxCache, InvalidRecordsAreRefusedWithTheirIndex) {
  psa::test::TempDir d;
  const struct {
    void (*spoil)(BoxRecord&);
    std::string expected;
  } cases[] = {
      {[](BoxRecord& b) { b.box.yaw = std::numeric_limits<double>::quiet_NaN(); },
       "box 2 (cluster 7) has non-finite yaw"},
      {[](BoxRecord& b) { b.box.cx = std::numeric_limits<double>::infinity(); }, "has non-finite cx"},
      {[](BoxRecord& b) { b.cluster = -1; }, "box 2 (cluster -1) has negative cluster id -1"},
      {[](BoxRecord& b) { b.tag.clear(); }, "has an empty tag"},
      {[](BoxRecord& b) { b.box.w = -0.5; }, "has negative size w"},
  };
  for (const auto& c : cases) {
    std::vector<BoxRecord> boxes = sample_boxes();
    c.spoil(boxes[2]);
    const std::string e = error_of([&] { write_box_cache(d / "bad.box", 30, boxes, {}); });
    EXPECT_TRUE(contains(e, c.expected)) << e;
    EXPECT_FALSE(fs::exists(d / "bad.box"));
  }
  EXPECT_TRUE(fs::is_empty(d.path()));
}

TEST(BoxCache, StringReferencePastTheTableIsCaught) {
  psa::test::TempDir d;
  const fs::path path = d / "f.box";
  const CacheHeader h = write_box_cache(path, 30, sample_boxes(), {});
  psa::test::overwrite_u32(path, h.header_size + 96 + 80, 100000);  // box 1's reason offset
  psa::test::reseal(path);
  const std::string e = error_of([&] { read_box_cache(path); });
  EXPECT_TRUE(contains(e, "box 1 (cluster 1): reason string at offset 100000")) << e;
  EXPECT_TRUE(contains(e, "runs past the")) << e;
}

TEST(BoxCache, RecordCountLargerThanPayloadIsCaught) {
  psa::test::TempDir d;
  const fs::path path = d / "f.box";
  write_box_cache(path, 30, sample_boxes(), {});
  psa::test::overwrite_u64(path, 24, 1000);
  psa::test::reseal(path);
  const std::string e = error_of([&] { read_box_cache(path); });
  EXPECT_TRUE(contains(e, "too short for 1000 box records")) << e;
}

TEST(BoxCache, NonFiniteValueInAFileIsCaught) {
  psa::test::TempDir d;
  const fs::path path = d / "f.box";
  const CacheHeader h = write_box_cache(path, 30, sample_boxes(), {});
  psa::test::overwrite_u64(path, h.header_size + 8 + 8 * 6, 0x7ff8000000000000ull);  // box 0's yaw = NaN
  psa::test::reseal(path);
  EXPECT_TRUE(contains(error_of([&] { read_box_cache(path); }), "box 0 (cluster 0) has non-finite yaw"));
}

TEST(BoxCache, ClusterCacheReaderRefusesABoxCache) {
  psa::test::TempDir d;
  write_box_cache(d / "f.box", 30, sample_boxes(), {});
  EXPECT_TRUE(contains(error_of([&] { read_cluster_cache(d / "f.box"); }), "wrong cache kind"));
}
