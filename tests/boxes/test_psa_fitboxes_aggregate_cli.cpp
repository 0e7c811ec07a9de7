// psa-fitboxes --aggregate end to end on psa-synth sequences clustered by psa-cluster: aggregated records in the
// cache, one world box per object through the poses, resume, shards by sequence and worker counts giving the same
// bytes, the dependency on the neighbours' cluster caches, and clear errors without poses.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "psa/common/cache/box_cache.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/poses.hpp"
#include "psa/preprocess/boxes/temporal_aggregation.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::tool;

namespace {

// Two psa-synth sequences of 6 v32 frames, clustered by psa-cluster.
struct SynthSet {
  SynthSet() {
    for (const std::string& command : {tool("psa-synth") + " -q --out " + root.string() + " --sequences 2 --frames 6 --sensor v32 --seed 11",
                                       tool("psa-cluster") + " -q " + root.string() + " --out " + clusters.string()}) {
      const auto r = run_command(command);
      EXPECT_EQ(r.exit_code, 0) << command << ": " << r.err;
    }
  }
  psa::test::TempDir dir;
  const fs::path root = dir / "ds";
  const fs::path clusters = dir / "clusters";
  psa::test::CommandResult fit(const std::string& extra, const fs::path& out) const {
    return run_command(tool("psa-fitboxes") + " " + root.string() + " -q --clusters " + clusters.string() + " --out " + out.string() + " " + extra);
  }
};

}  // namespace

TEST(PsaFitboxesAggregate, OneWorldBoxPerObjectResumeShardsAndJobs) {
  SynthSet s;
  const fs::path out = s.dir / "agg";
  // Static objects only here (a moving object's box follows it from scan to scan).
  auto r = s.fit("--aggregate 3 -j 1 --set aggregate.moving=false", out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto frames = psa::data::discover_frames(s.root);
  const auto poses = psa::data::frame_poses(frames, true);
  // Every aggregated record, moved into the world, belongs to a group of exactly aggregated_frames records (one per
  // frame) with the same world box.
  std::map<std::tuple<long, long, long>, std::vector<std::pair<std::string, psa::Box3D>>> groups;
  std::map<std::tuple<long, long, long>, std::uint32_t> sizes;
  std::size_t aggregated = 0, records = 0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const auto cache = psa::cache::read_box_cache(out / (frames[f].id + ".box"));
    for (const auto& b : cache.boxes) {
      ++records;
      if (b.aggregated_frames == 0) continue;
      ++aggregated;
      const psa::Box3D w = psa::preprocess::move_box(b.box, *poses[f], Eigen::Isometry3d::Identity());
      const auto key = std::make_tuple(std::lround(w.cx * 1e3), std::lround(w.cy * 1e3), std::lround(w.cz * 1e3));
      groups[key].emplace_back(frames[f].id, w);
      sizes[key] = b.aggregated_frames;
    }
  }
  std::printf("%zu of %zu records aggregated, %zu objects\n", aggregated, records, groups.size());
  EXPECT_GT(aggregated, records / 10);
  for (const auto& [key, members] : groups) {
    EXPECT_EQ(members.size(), sizes[key]);
    std::set<std::string> distinct;
    for (const auto& [id, w] : members) {
      distinct.insert(id);
      EXPECT_NEAR(w.cx, members[0].second.cx, 1e-6);
      EXPECT_NEAR(w.cy, members[0].second.cy, 1e-6);
      EXPECT_NEAR(std::remainder(w.yaw - members[0].second.yaw, M_PI), 0.0, 1e-6);
      EXPECT_EQ(w.l, members[0].second.l);
    }
    EXPECT_EQ(distinct.size(), members.size());  // one record per frame
  }
  const auto first = psa::test::read_tree(out);
  // Resume: nothing to redo, nothing rewritten.
  r = s.fit("--aggregate 3 -j 1 --set aggregate.moving=false --summary " + (s.dir / "again.json").string(), out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(psa::test::read_bytes(s.dir / "again.json").find("\"skipped\": 12"), std::string::npos) << psa::test::read_bytes(s.dir / "again.json");
  EXPECT_EQ(psa::test::read_tree(out), first);
  // Two workers, and two shards (whole sequences each), give the same bytes.
  ASSERT_EQ(s.fit("--aggregate 3 -j 2 --set aggregate.moving=false", s.dir / "jobs2").exit_code, 0);
  EXPECT_EQ(psa::test::read_tree(s.dir / "jobs2"), first);
  for (const char* shard : {"0/2", "1/2"})
    ASSERT_EQ(s.fit("--aggregate 3 --set aggregate.moving=false --shard " + std::string(shard), s.dir / "shards").exit_code, 0);
  EXPECT_EQ(psa::test::read_tree(s.dir / "shards"), first);
  // With moving objects too (the default): the same bytes for any worker count.
  ASSERT_EQ(s.fit("--aggregate 3 -j 1", s.dir / "moving1").exit_code, 0);
  ASSERT_EQ(s.fit("--aggregate 3 -j 2", s.dir / "moving2").exit_code, 0);
  EXPECT_EQ(psa::test::read_tree(s.dir / "moving1"), psa::test::read_tree(s.dir / "moving2"));
  EXPECT_NE(psa::test::read_tree(s.dir / "moving1"), first);
  // Without --aggregate the boxes differ (and are not taken as up to date).
  ASSERT_EQ(s.fit("", out).exit_code, 0);
  EXPECT_NE(psa::test::read_tree(out), first);
}

TEST(PsaFitboxesAggregate, NeighboursMakeBoxesStaleAndPosesAreRequired) {
  SynthSet s;
  const fs::path out = s.dir / "agg";
  ASSERT_EQ(s.fit("--aggregate 2", out).exit_code, 0);
  // Re-clustering frame 3 of sequence 00 (different parameters) makes the whole block stale, not only frame 3.
  psa::test::write_bytes(s.dir / "one.txt", "00/000003\n");
  auto r = run_command(tool("psa-cluster") + " -q " + s.root.string() + " --out " + s.clusters.string() + " --force --min-cluster-size 25 --frames " +
                       (s.dir / "one.txt").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = s.fit("--aggregate 2 --summary " + (s.dir / "stale.json").string(), out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string stale = psa::test::read_bytes(s.dir / "stale.json");
  EXPECT_NE(stale.find("\"done\": 6"), std::string::npos) << stale;  // all of sequence 00's block
  EXPECT_NE(stale.find("\"skipped\": 6"), std::string::npos) << stale;  // sequence 01 untouched
  // A missing neighbour cluster cache fails the frames that need it, naming the file.
  fs::remove(s.clusters / "01" / "000002.clu");
  r = s.fit("--aggregate 2 --force", s.dir / "missing");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("01/000002.clu"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("neighbours"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(s.dir / "missing" / "00" / "000000.box"));  // the other sequence is fine
  // Without poses.txt the run stops before any frame, naming the file.
  fs::remove(s.root / "sequences" / "00" / "poses.txt");
  r = s.fit("--aggregate 2", s.dir / "noposes");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("poses.txt"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(s.dir / "noposes" / "00"));
  // Usage errors exit 2.
  EXPECT_EQ(s.fit("--aggregate -1", s.dir / "x").exit_code, 2);
  EXPECT_EQ(s.fit("--aggregate 2 --set aggregate.min_overlap=0", s.dir / "x").exit_code, 2);
  EXPECT_EQ(s.fit("--aggregate 2 --oracle-gt", s.dir / "x").exit_code, 2);
}
