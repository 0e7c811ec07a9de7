#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/hash.hpp"
#include "psa/data/frame.hpp"
#include "test_support.hpp"

namespace {

// Cluster 0: the points in a 5 x 6 m patch ahead of the car, above the ground; its box encloses them.
// Cluster 1 has a box but no points (the tool skips it with a warning).
void write_caches(const std::filesystem::path& bin, const std::filesystem::path& clu, const std::filesystem::path& box) {
  psa::data::FrameRef ref;
  ref.points = bin;
  ref.format = psa::data::FrameFormat::kitti;
  const auto frame = psa::data::read_frame(ref);
  std::vector<std::int32_t> labels(frame.cloud.size(), -1);
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (frame.cloud.x[i] > 5 && frame.cloud.x[i] < 10 && std::abs(frame.cloud.y[i]) < 3 && frame.cloud.z[i] > -1.3f)
      labels[i] = 0;
  psa::cache::Provenance prov;
  prov.source = psa::file_identity(bin);
  const auto header = psa::cache::write_cluster_cache(clu, labels, prov);
  prov.dependency_hash = psa::cache::content_id(header);
  std::vector<psa::cache::BoxRecord> boxes(2);
  boxes[0].cluster = 0;
  boxes[0].box = {7.5, 0, 0.5, 5.2, 6.2, 4, 0};
  boxes[1].cluster = 1;
  boxes[1].box = {20, 0, 0, 1, 1, 1, 0};
  psa::cache::write_box_cache(box, labels.size(), boxes, prov);
}

}  // namespace

TEST(PsaAugmentCli, WritesPreviewsAndSummaryReproducibly) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  psa::test::TempDir dir;
  write_caches(bin, dir / "f.clu", dir / "f.box");
  const std::string base = psa::test::tool("psa-augment") + " " + bin.string() + " --clusters " +
                           (dir / "f.clu").string() + " --boxes " + (dir / "f.box").string() + " --seed 3";
  const auto r = psa::test::run_command(base + " -o " + (dir / "a").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto summary = nlohmann::json::parse(r.out);
  EXPECT_EQ(summary["views"]["original"]["points"], 124668);
  EXPECT_EQ(summary["views"]["original"]["boxes"], 1);
  EXPECT_FALSE(summary["beam_sensor"].get<std::string>().empty());
  EXPECT_NE(r.err.find("cluster 1 has no points"), std::string::npos) << r.err;
  for (const char* view : {"original", "query", "key"})
    for (const char* kind : {"_range.png", "_bev.png"}) {
      const auto bytes = psa::test::read_bytes(dir / "a" / (std::string(view) + kind));
      ASSERT_GT(bytes.size(), 100u) << view << kind;
      EXPECT_EQ(bytes.substr(1, 3), "PNG");
    }
  const auto again = psa::test::run_command(base + " -o " + (dir / "b").string());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(again.out, r.out);
  EXPECT_EQ(psa::test::read_bytes(dir / "a" / "key_bev.png"), psa::test::read_bytes(dir / "b" / "key_bev.png"));
  EXPECT_EQ(psa::test::read_bytes(dir / "a" / "query_range.png"), psa::test::read_bytes(dir / "b" / "query_range.png"));
}

TEST(PsaAugmentCli, BadInputsExitWithClearMessages) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  psa::test::TempDir dir;
  const std::string tool = psa::test::tool("psa-augment");
  auto r = psa::test::run_command(tool + " " + bin.string() + " -o " + (dir / "o").string() + " --set beam.sensors=v99");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("v99"), std::string::npos) << r.err;
  r = psa::test::run_command(tool + " " + bin.string() + " -o " + (dir / "o").string() + " --set beam.colour=red");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = psa::test::run_command(tool + " " + (dir / "missing.bin").string() + " -o " + (dir / "o").string());
  EXPECT_EQ(r.exit_code, 1);
  psa::test::write_bytes(dir / "short.bin", std::string(10, '\0'));
  r = psa::test::run_command(tool + " " + (dir / "short.bin").string() + " --format kitti -o " + (dir / "o").string());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  psa::test::write_bytes(dir / "bad.yaml", "view_augmentations:\n  - {op: spin}\n");
  r = psa::test::run_command(tool + " " + bin.string() + " -o " + (dir / "o").string() + " --pipeline " +
                             (dir / "bad.yaml").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown op 'spin'"), std::string::npos) << r.err;
}
