// End-to-end tests of the psa-inspect tool.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "cache_test_util.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/labels_i32.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::cache;
using nlohmann::json;

using psa::test::contains;

namespace {


std::string quoted(const fs::path& p) {
  // Built by appending: GCC 12 warns falsely (-Wrestrict) on "'" + std::string&&.
  std::string q(1, '\'');
  q.append(p.string());
  q.push_back('\'');
  return q;
}

psa::test::CommandResult inspect(const std::string& args) {
  return psa::test::run_command(psa::test::tool("psa-inspect") + " " + args);
}

struct InspectFixture : ::testing::Test {
  psa::test::TempDir dir;
  fs::path frame = psa::test::write_frame(dir / "frame.bin", 20);
  fs::path clusters = dir / "frame.clu";
  fs::path boxes = dir / "frame.box";
  std::vector<std::int32_t> labels = psa::test::sample_labels(20);
  CacheHeader cluster_header;

  void SetUp() override {
    if (!fs::exists(psa::test::tool("psa-inspect"))) GTEST_SKIP() << "psa-inspect not built";
    cluster_header = write_cluster_cache(clusters, labels, psa::test::provenance_for(frame));
    Provenance p = psa::test::provenance_for(frame, "fit: closeness");
    p.dependency_hash = content_id(cluster_header);
    std::vector<BoxRecord> records(2);
    records[0].cluster = 0;
    records[0].box = {1.5, -2.25, 0.75, 4.0, 1.8, 1.5, 0.125};
    records[0].points = 4;
    records[0].method = "lshape-closeness";
    records[1].cluster = 2;
    records[1].box = {3.0, 1.0, -1.0, 0.1, 0.2, 0.3, -1.0};
    records[1].points = 4;
    records[1].tag = "vol_too_small";
    records[1].reason = "volume 0.006 m^3 < 0.1";
    records[1].method = "lshape-closeness";
    write_box_cache(boxes, 20, records, p);
  }
};

}  // namespace

TEST_F(InspectFixture, TextSummaryOfClusterCache) {
  const auto r = inspect(quoted(clusters));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "cluster cache, format 1")) << r.out;
  EXPECT_TRUE(contains(r.out, "points           20\n")) << r.out;
  EXPECT_TRUE(contains(r.out, "clusters         3\n")) << r.out;
  EXPECT_TRUE(contains(r.out, "ground           4 (20.0%)")) << r.out;
  EXPECT_TRUE(contains(r.out, "source frame     320 bytes, xxh3 " + psa::to_hex(psa::file_identity(frame).hash)))
      << r.out;
  EXPECT_TRUE(contains(r.out, "params hash      " + psa::to_hex(hash_params("eps: 0.25")))) << r.out;
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST_F(InspectFixture, TextSummaryOfBoxCacheWithList) {
  const auto r = inspect(quoted(boxes) + " --list");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "box cache, format 1")) << r.out;
  EXPECT_TRUE(contains(r.out, "boxes            2: accepted 1, vol_too_small 1")) << r.out;
  EXPECT_TRUE(contains(r.out, "dependency       " + psa::to_hex(content_id(cluster_header)))) << r.out;
  EXPECT_TRUE(contains(r.out, "box 1 cluster 2: center (3.000, 1.000, -1.000)")) << r.out;
  EXPECT_TRUE(contains(r.out, "(volume 0.006 m^3 < 0.1)")) << r.out;
}

TEST_F(InspectFixture, JsonOfClusterCache) {
  const auto r = inspect(quoted(clusters) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["kind"], "cluster");
  EXPECT_EQ(j["counts"]["points"], 20);
  EXPECT_EQ(j["counts"]["ground"], 4);
  EXPECT_EQ(j["counts"]["noise"], 4);
  EXPECT_EQ(j["counts"]["clusters"], 3);
  EXPECT_EQ(j["cluster_sizes"], json::array({4, 4, 4}));
  EXPECT_EQ(j["header"]["magic"], "PSACLU01");
  EXPECT_EQ(j["header"]["source"]["size"], 320);
  EXPECT_EQ(j["header"]["header_checksum"], psa::to_hex(cluster_header.header_checksum));
  EXPECT_TRUE(j["header"]["dependency_hash"].is_null());
  EXPECT_EQ(j["header"]["metadata"]["tool"], "test");  // metadata text that is JSON comes out as JSON
}

TEST_F(InspectFixture, JsonOfBoxCacheFollowsBoxesJsonConvention) {
  const auto r = inspect(quoted(boxes) + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_EQ(j["boxes"].size(), 2u);
  const json& b = j["boxes"][1];
  EXPECT_EQ(b["center"], json::array({3.0, 1.0, -1.0}));
  EXPECT_EQ(b["lwh"], json::array({0.1, 0.2, 0.3}));
  EXPECT_EQ(b["yaw"], -1.0);
  EXPECT_EQ(b["points"], 4);
  EXPECT_EQ(b["tag"], "vol_too_small");
  EXPECT_EQ(b["reason"], "volume 0.006 m^3 < 0.1");
  EXPECT_EQ(b["method"], "lshape-closeness");
  EXPECT_EQ(b["cluster"], 2);
  EXPECT_EQ(j["boxes"][0]["yaw"], 0.125);
  EXPECT_EQ(j["tags"]["accepted"], 1);
  EXPECT_EQ(j["header"]["magic"], "PSABOX01");
  EXPECT_EQ(j["header"]["dependency_hash"], psa::to_hex(content_id(cluster_header)));
}

TEST_F(InspectFixture, LabelsExportEqualsWrittenLabels) {
  const fs::path out = dir / "labels.i32";
  auto r = inspect(quoted(clusters) + " --labels-i32 " + quoted(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(psa::test::read_bytes(out), encode_i32(labels));
  EXPECT_TRUE(psa::test::temp_files_in(dir.path()).empty());

  r = inspect(quoted(clusters) + " --labels-i32 -");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, encode_i32(labels)) << "stdout carries only the labels";
}

TEST_F(InspectFixture, CorruptedCacheFailsNamingTheCheck) {
  psa::test::flip_byte(clusters, cluster_header.header_size + 50);
  auto r = inspect(quoted(clusters));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "psa-inspect: error: " + clusters.string() + ": payload checksum mismatch")) << r.err;

  r = inspect(quoted(clusters) + " --json");
  EXPECT_EQ(r.exit_code, 1);
  const json j = json::parse(r.out);
  EXPECT_TRUE(contains(j["error"].get<std::string>(), "payload checksum mismatch")) << r.out;

  const fs::path out = dir / "labels.i32";
  r = inspect(quoted(clusters) + " --labels-i32 " + quoted(out));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(fs::exists(out)) << "no export from a corrupt cache";
}

TEST_F(InspectFixture, TruncatedAndForeignFilesFail) {
  psa::test::truncate_file(boxes, 100);
  auto r = inspect(quoted(boxes));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "truncated")) << r.err;
  r = inspect(quoted(frame));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "bad magic (expected PSACLU01 or PSABOX01")) << r.err;
}

TEST_F(InspectFixture, FrameCheckPassesAndFails) {
  auto r = inspect(quoted(clusters) + " " + quoted(boxes) + " --frame " + quoted(frame));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "frame check      ok")) << r.out;

  const fs::path other = psa::test::write_frame(dir / "other.bin", 20, 1.0f);
  r = inspect(quoted(clusters) + " --frame " + quoted(other));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "stale: source frame changed")) << r.err;
  EXPECT_TRUE(contains(r.out, "frame check      FAILED")) << r.out;

  r = inspect(quoted(clusters) + " --json --frame " + quoted(other));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(json::parse(r.out)["frame_check"]["ok"], false);
}

TEST_F(InspectFixture, FramePointCountMismatchFails) {
  // A cache that claims the right frame identity but a different point count (a writer bug).
  const fs::path wrong = dir / "wrong.clu";
  write_cluster_cache(wrong, psa::test::sample_labels(19), psa::test::provenance_for(frame));
  const auto r = inspect(quoted(wrong) + " --frame " + quoted(frame));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "point count 19 does not match source frame's 20")) << r.err;
}

TEST_F(InspectFixture, SeveralCachesAreEachReported) {
  const fs::path bad = dir / "bad.clu";
  psa::test::write_bytes(bad, "");
  const auto r = inspect(quoted(clusters) + " " + quoted(bad) + " " + quoted(boxes) + " --json");
  EXPECT_EQ(r.exit_code, 1);
  const json j = json::parse(r.out);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 3u);
  EXPECT_EQ(j[0]["kind"], "cluster");
  EXPECT_TRUE(contains(j[1]["error"].get<std::string>(), "empty file"));
  EXPECT_EQ(j[2]["kind"], "box");
  EXPECT_TRUE(contains(r.err, "1 of 3 caches failed")) << r.err;
}

TEST_F(InspectFixture, UsageErrorsExitTwo) {
  // CLI11's own parse errors (missing CACHE, non-existent --frame) are usage errors: exit code 2.
  for (const std::string& args : {std::string(""), quoted(clusters) + " --frame " + quoted(dir / "missing.bin")})
    EXPECT_EQ(inspect(args).exit_code, 2) << args;
  auto r = inspect(quoted(boxes) + " --labels-i32 " + quoted(dir / "x.i32"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(contains(r.err, "--labels-i32 needs a cluster cache")) << r.err;
  EXPECT_EQ(inspect(quoted(clusters) + " " + quoted(clusters) + " --labels-i32 x.i32").exit_code, 2);
  EXPECT_EQ(inspect(quoted(clusters) + " --json --labels-i32 -").exit_code, 2);
  psa::test::write_bytes(dir / "notes.txt", "not a frame");
  r = inspect(quoted(clusters) + " --frame " + quoted(dir / "notes.txt"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(contains(r.err, "unknown frame format")) << r.err;
}

TEST(InspectReal, OracleLabelsSurviveCacheAndExportByteForByte) {
  PSA_REQUIRE_REAL_FRAME(frame, "kitti_obj_000008_fov.bin");
  const fs::path oracle = *psa::test::shared_dir() / "reference/oracle/kitti_obj_000008_fov.hdbscan_eps0.25.i32";
  if (!fs::exists(oracle)) GTEST_SKIP() << "oracle labels " << oracle << " not found";
  if (!fs::exists(psa::test::tool("psa-inspect"))) GTEST_SKIP() << "psa-inspect not built";
  psa::test::TempDir d;
  Provenance p;
  p.source = psa::file_identity(frame);
  write_cluster_cache(d / "k.clu", read_i32_file(oracle), p);
  const auto r = inspect(quoted(d / "k.clu") + " --frame " + quoted(frame) + " --labels-i32 " + quoted(d / "k.i32"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(psa::test::read_bytes(d / "k.i32"), psa::test::read_bytes(oracle));
  EXPECT_TRUE(contains(r.out, "points           17238")) << r.out;
}

TEST(InspectReal, GroundTruthBoxesRoundTripThroughJson) {
  PSA_REQUIRE_REAL_FRAME(frame, "kitti_obj_000008_fov.bin");
  PSA_REQUIRE_REAL_FRAME(boxes_json, "kitti_obj_000008_fov.boxes.json");
  if (!fs::exists(psa::test::tool("psa-inspect"))) GTEST_SKIP() << "psa-inspect not built";
  const json gt = json::parse(psa::test::read_bytes(boxes_json));
  std::vector<BoxRecord> records;
  for (const json& g : gt["boxes"]) {
    BoxRecord b;
    b.cluster = static_cast<std::int32_t>(records.size());
    b.box = {g["center"][0], g["center"][1], g["center"][2], g["lwh"][0], g["lwh"][1], g["lwh"][2], g["yaw"]};
    b.points = g["num_pts_in_box_here"];
    b.method = "ground-truth";
    records.push_back(b);
  }
  ASSERT_EQ(records.size(), 6u);
  psa::test::TempDir d;
  Provenance p;
  p.source = psa::file_identity(frame);
  write_box_cache(d / "k.box", psa::data::read_kitti_bin(frame).size(), records, p);
  const auto r = inspect(quoted(d / "k.box") + " --json --frame " + quoted(frame));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json out = json::parse(r.out);
  ASSERT_EQ(out["boxes"].size(), gt["boxes"].size());
  for (std::size_t i = 0; i < gt["boxes"].size(); ++i) {
    EXPECT_EQ(out["boxes"][i]["center"], gt["boxes"][i]["center"]);
    EXPECT_EQ(out["boxes"][i]["lwh"], gt["boxes"][i]["lwh"]);
    EXPECT_EQ(out["boxes"][i]["yaw"], gt["boxes"][i]["yaw"]);
    EXPECT_EQ(out["boxes"][i]["points"], gt["boxes"][i]["num_pts_in_box_here"]);
  }
  EXPECT_EQ(out["frame_check"]["ok"], true);
}

TEST(InspectReal, NuScenesFramePointCountIsChecked) {
  PSA_REQUIRE_REAL_FRAME(frame, "nuscenes_LIDAR_TOP_1532402927647951.pcd.bin");
  if (!fs::exists(psa::test::tool("psa-inspect"))) GTEST_SKIP() << "psa-inspect not built";
  psa::test::TempDir d;
  Provenance p;
  p.source = psa::file_identity(frame);
  write_box_cache(d / "n.box", 34688, std::vector<BoxRecord>{}, p);  // README: 34 688 points, 20 bytes each
  auto r = inspect(quoted(d / "n.box") + " --frame " + quoted(frame));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  write_box_cache(d / "n.box", 34688 * 20 / 16, std::vector<BoxRecord>{}, p);  // counted as if float32x4
  r = inspect(quoted(d / "n.box") + " --frame " + quoted(frame));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "point count 43360 does not match source frame's 34688")) << r.err;
}
