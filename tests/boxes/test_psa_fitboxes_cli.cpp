// End-to-end tests of psa-fitboxes on small generated datasets with hand-made cluster caches: results,
// resume and --force, staleness when the cluster cache changes, failures, shards, usage errors and --eval.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "boxes_test_data.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/hash.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::tool;

namespace {

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(psa::read_file(p)); }

struct Dataset {
  psa::test::TempDir dir;
  fs::path root = dir / "ds", clusters = dir / "clusters", boxes = dir / "boxes";
  explicit Dataset(int frames) { psa::test::make_box_dataset(root, clusters, frames); }
  // psa-fitboxes on the dataset with extra arguments, summary to `summary`.
  psa::test::CommandResult fit(const std::string& extra, const fs::path& out, const std::string& summary = "") const {
    std::string cmd = tool("psa-fitboxes") + " " + root.string() + " -q --clusters " + clusters.string() + " --out " +
                      out.string() + " " + extra;
    if (!summary.empty()) cmd += " --summary " + (dir / summary).string();
    return run_command(cmd);
  }
  nlohmann::json summary(const std::string& name) const { return read_json(dir / name); }
};

}  // namespace

TEST(PsaFitboxes, BoxesTagsResumeForceAndDeterminism) {
  Dataset d(4);
  auto r = d.fit("-j 1", d.boxes, "s1.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto s = d.summary("s1.json");
  EXPECT_EQ(s["done"], 4);
  EXPECT_EQ(s["failed"], 0);
  EXPECT_EQ(s["method"], "lshape-closeness");
  EXPECT_EQ(s["filters"], "modest");
  EXPECT_DOUBLE_EQ(s["stats"]["accepted"]["mean"].get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(s["stats"]["tag_floating"]["mean"].get<double>(), 1.0);
  const auto first = psa::test::read_tree(d.boxes);
  ASSERT_EQ(first.size(), 4u);
  for (int f = 0; f < 4; ++f) {
    const std::string name = psa::test::frame_name(f);
    const auto bc = psa::cache::read_box_cache(d.boxes / "00" / (name + ".box"));
    const auto cc = psa::cache::read_cluster_cache(d.clusters / "00" / (name + ".clu"));
    ASSERT_EQ(bc.boxes.size(), 4u);
    EXPECT_EQ(bc.header.point_count, cc.labels.size());
    EXPECT_EQ(bc.header.provenance.dependency_hash, psa::cache::content_id(cc.header));
    EXPECT_EQ(bc.header.provenance.source, psa::file_identity(d.root / "sequences/00/velodyne" / (name + ".bin")));
    for (int c = 0; c < 3; ++c) {
      EXPECT_TRUE(bc.boxes[c].accepted()) << bc.boxes[c].tag;
      EXPECT_NEAR(bc.boxes[c].box.l, 4.2, 0.1);
      EXPECT_EQ(bc.boxes[c].method, "lshape-closeness");
    }
    // The blob stays in the cache, with its tag and the numbers behind it.
    EXPECT_EQ(bc.boxes[3].tag, "floating");
    EXPECT_NE(bc.boxes[3].reason.find("above the ground"), std::string::npos);
  }
  // Up to date: everything skipped, nothing rewritten.
  r = d.fit("", d.boxes, "s2.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(d.summary("s2.json")["skipped"], 4);
  EXPECT_EQ(psa::test::read_tree(d.boxes), first);
  // Two jobs and --force give the same bytes.
  r = d.fit("-j 2", d.dir / "boxes2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(psa::test::read_tree(d.dir / "boxes2"), first);
  r = d.fit("--force", d.boxes, "s3.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(d.summary("s3.json")["done"], 4);
  EXPECT_EQ(psa::test::read_tree(d.boxes), first);
  // Other parameters make every cache stale.
  r = d.fit("--method pca", d.boxes, "s4.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(d.summary("s4.json")["done"], 4);
  EXPECT_EQ(psa::cache::read_box_cache(d.boxes / "00/000000.box").boxes[0].method, "pca");
  r = d.fit("--method pca --set filters.min_points=20", d.boxes, "s5.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(d.summary("s5.json")["done"], 4);
}

TEST(PsaFitboxes, StaleWhenTheClusterCacheChanges) {
  Dataset d(3);
  ASSERT_EQ(d.fit("", d.boxes).exit_code, 0);
  // Frame 1 re-clustered with the blob merged into car 0; frame 2 rewritten with identical labels but other
  // clustering parameters (a different cluster cache all the same).
  auto scene = psa::test::box_scene(1);
  for (auto& l : scene.labels)
    if (l == 3) l = 0;
  psa::test::write_clusters(d.root, d.clusters, 1, scene.labels);
  psa::test::write_clusters(d.root, d.clusters, 2, psa::test::box_scene(2).labels, 99);
  auto r = d.fit("", d.boxes, "s.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto s = d.summary("s.json");
  EXPECT_EQ(s["done"], 2);
  EXPECT_EQ(s["skipped"], 1);
  const auto bc = psa::cache::read_box_cache(d.boxes / "00/000001.box");
  EXPECT_EQ(bc.boxes.size(), 3u);
  EXPECT_EQ(bc.header.provenance.dependency_hash,
            psa::cache::content_id(psa::cache::read_cluster_cache(d.clusters / "00/000001.clu").header));
}

TEST(PsaFitboxes, BadInputFailsClearlyAndLeavesNoPartialCache) {
  Dataset d(4);
  // Frame 1: truncated cluster cache. Frame 2: no cluster cache. Frame 3: the frame changed after clustering.
  const fs::path clu1 = d.clusters / "00/000001.clu";
  const std::string bytes = psa::read_file(clu1);
  psa::test::write_bytes(clu1, bytes.substr(0, bytes.size() - 9));
  fs::remove(d.clusters / "00/000002.clu");
  auto changed = psa::test::box_scene(3).cloud;
  changed.x[0] += 0.5f;
  psa::data::write_kitti_bin(d.root / "sequences/00/velodyne/000003.bin", changed);
  auto r = d.fit("", d.boxes, "s.json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("000001.clu"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("00/000001"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no cluster cache"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("stale"), std::string::npos) << r.err;
  const auto s = d.summary("s.json");
  EXPECT_EQ(s["done"], 1);
  EXPECT_EQ(s["failed"], 3);
  ASSERT_EQ(s["failed_frames"].size(), 3u);
  EXPECT_EQ(s["failed_frames"][0]["frame"], "00/000001");
  EXPECT_TRUE(fs::exists(d.boxes / "00/000000.box"));
  for (const char* f : {"00/000001.box", "00/000002.box", "00/000003.box"}) EXPECT_FALSE(fs::exists(d.boxes / f)) << f;
  for (const auto& e : fs::recursive_directory_iterator(d.boxes)) EXPECT_FALSE(psa::is_atomic_temp_name(e.path()));
  // A box cache in place of a cluster cache is refused too.
  fs::copy_file(d.boxes / "00/000000.box", d.clusters / "00/000002.clu");
  r = d.fit("", d.dir / "other");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("000002.clu"), std::string::npos) << r.err;
}

TEST(PsaFitboxes, ShardsCoverEveryFrameOnce) {
  Dataset d(7);
  std::map<std::string, int> seen;
  for (int shard = 0; shard < 3; ++shard) {
    const fs::path out = d.dir / ("shard" + std::to_string(shard));
    auto r = d.fit("--shard " + std::to_string(shard) + "/3", out);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    for (const auto& [name, bytes] : psa::test::read_tree(out)) ++seen[name];
  }
  EXPECT_EQ(seen.size(), 7u);
  for (const auto& [name, count] : seen) EXPECT_EQ(count, 1) << name;
}

TEST(PsaFitboxes, FilterPresetsDecideTheTags) {
  Dataset d(2);
  auto r = d.fit("--filters none", d.dir / "none", "none.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_DOUBLE_EQ(d.summary("none.json")["stats"]["accepted"]["mean"].get<double>(), 4.0);
  r = d.fit("--filters psa --z-range ground", d.dir / "psa", "psa.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(d.summary("psa.json")["filters"], "psa");
  const auto bc = psa::cache::read_box_cache(d.dir / "psa/00/000000.box");
  EXPECT_EQ(bc.boxes[3].tag, "floating");
  EXPECT_NEAR(bc.boxes[0].box.cz - bc.boxes[0].box.h / 2, -1.7, 1e-4);  // bottom on the ground
}

TEST(PsaFitboxes, EvalScoresAgainstGtBoxes) {
  Dataset d(3);
  auto r = d.fit("--eval", d.boxes, "s.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto e = d.summary("s.json")["eval"];
  ASSERT_TRUE(e.contains("car")) << e.dump();
  EXPECT_EQ(e["car"]["objects"], 9);
  EXPECT_EQ(e["car"]["accepted"], 9);
  EXPECT_GT(e["car"]["median_bev_iou"].get<double>(), 0.9);
  EXPECT_LT(e["car"]["median_yaw_error_mod180_deg"].get<double>(), 1.0);
  // Up-to-date frames are still evaluated.
  r = d.fit("--eval", d.boxes, "s2.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(d.summary("s2.json")["eval"]["car"]["objects"], 9);
}

TEST(PsaFitboxes, UsageErrors) {
  Dataset d(1);
  auto r = d.fit("--method ransac", d.boxes);
  EXPECT_EQ(r.exit_code, 2);
  r = d.fit("--set fit.methd=pca", d.boxes);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("fit.methd"), std::string::npos) << r.err;
  r = d.fit("--set fit.angle_step_deg=0", d.boxes);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("angle_step_deg"), std::string::npos) << r.err;
  r = run_command(tool("psa-fitboxes") + " " + d.root.string() + " --out " + d.boxes.string());
  EXPECT_EQ(r.exit_code, 2);
  r = run_command(tool("psa-fitboxes") + " " + (d.dir / "missing").string() + " --clusters x --out y");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(fs::exists(d.boxes));
}

TEST(PsaFitboxes, OracleWritesTheGtBoxes) {
  Dataset d(3);
  auto r = d.fit("", d.boxes);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path oracle = d.dir / "oracle";
  r = d.fit("--oracle-gt --eval", oracle, "o.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Every accepted record is one of the frame's GT boxes, exactly; the rest are rejected as no_gt. (The test
  // scene's car sides lie on the GT box faces, so only some clusters have half their points inside.)
  std::size_t accepted = 0;
  for (const auto& entry : fs::recursive_directory_iterator(oracle)) {
    if (entry.path().extension() != ".box") continue;
    const auto gt = psa::data::read_boxes_json(d.root / "sequences/00/boxes" / entry.path().filename().replace_extension(".json"));
    for (const auto& rec : psa::cache::read_box_cache(entry.path()).boxes) {
      if (!rec.accepted()) {
        EXPECT_EQ(rec.tag, "no_gt");
        continue;
      }
      ++accepted;
      EXPECT_EQ(rec.method, "gt-oracle");
      bool found = false;
      for (const auto& g : gt) found = found || (g.box.cx == rec.box.cx && g.box.cy == rec.box.cy && g.box.yaw == rec.box.yaw && g.box.l == rec.box.l);
      EXPECT_TRUE(found) << "accepted oracle box is not a GT box of " << entry.path();
    }
  }
  EXPECT_GE(accepted, 3u);
  const auto e = d.summary("o.json")["eval"];
  EXPECT_EQ(e["car"]["objects"], 9);
  EXPECT_EQ(e["car"]["accepted"].get<std::size_t>(), accepted);
  // The oracle cache is not the fitted cache: the parameters differ, so a fitted run over it recomputes.
  r = d.fit("", oracle, "refit.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(d.summary("refit.json")["done"], 3) << d.summary("refit.json").dump();
  EXPECT_EQ(d.summary("refit.json")["skipped"], 0);

  // Frames without GT boxes cannot have oracle targets.
  for (const auto& entry : fs::recursive_directory_iterator(d.root))
    if (entry.path().extension() == ".json" && entry.path().parent_path().filename() == "boxes") fs::remove(entry.path());
  r = d.fit("--oracle-gt", d.dir / "oracle2");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("no GT boxes file"), std::string::npos) << r.err;
}
