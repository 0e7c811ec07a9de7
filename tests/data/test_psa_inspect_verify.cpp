// psa-inspect --verify end to end: a synthetic dataset clustered with psa-cluster in 3 shards, one of them
// skipped; verify must list exactly the skipped frames, pass once that shard has run, and catch a flipped
// byte, a changed source frame, changed parameters and a box cache fitted to an older cluster cache.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::tool;

namespace {

constexpr int kFrames = 9;

// A small ground ring pattern with a few box-shaped objects: enough for Patchwork++ and HDBSCAN, small enough
// that clustering 9 frames takes a fraction of a second.
psa::PointCloud small_scene(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  psa::PointCloud c;
  for (float r = 3.f; r < 25.f; r *= 1.08f)
    for (int a = 0; a < 360; a += 2) {
      const float t = static_cast<float>(a) * 3.14159265f / 180.f;
      c.push_back(r * std::cos(t), r * std::sin(t), -1.73f + 0.01f * u(rng), 0.3f);
    }
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i < 200; ++i) c.push_back(6.f + 4.f * k + 0.6f * u(rng), (k % 2 ? 4.f : -4.f) + 0.6f * u(rng), -1.0f + 0.5f * u(rng), 0.5f);
  return c;
}

std::string frame_id(int f) {
  char id[16];
  std::snprintf(id, sizeof id, "00/%06d", f);
  return id;
}

fs::path frame_file(const fs::path& ds, int f) {
  char name[16];
  std::snprintf(name, sizeof name, "%06d.bin", f);
  return ds / "sequences" / "00" / "velodyne" / name;
}

std::vector<std::string> read_lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

struct VerifyFixture : ::testing::Test {
  psa::test::TempDir dir;
  fs::path ds = dir / "ds", clusters = dir / "clusters", missing = dir / "missing.txt";

  void SetUp() override {
    for (const char* t : {"psa-inspect", "psa-cluster"})
      if (!fs::exists(tool(t))) GTEST_SKIP() << t << " not built";
    for (int f = 0; f < kFrames; ++f) psa::data::write_kitti_bin(frame_file(ds, f), small_scene(40 + static_cast<unsigned>(f)));
  }
  psa::test::CommandResult cluster(const std::string& args) {
    return run_command(tool("psa-cluster") + " " + ds.string() + " -q -j 1 --out " + clusters.string() + " " + args);
  }
  psa::test::CommandResult verify(const std::string& args = "") {
    return run_command(tool("psa-inspect") + " --verify " + ds.string() + " --clusters " + clusters.string() + " --missing-list " +
                       missing.string() + " " + args);
  }
};

TEST_F(VerifyFixture, SkippedShardIsListedThenFixedByRunningIt) {
  for (const char* shard : {"0/3", "2/3"}) ASSERT_EQ(cluster(std::string("--shard ") + shard).exit_code, 0) << shard;
  // The frames without a cache are shard 1's (the shards partition the frames: psa-cluster's own tests).
  std::vector<std::string> expected;
  for (int f = 0; f < kFrames; ++f)
    if (!fs::exists(clusters / (frame_id(f) + ".clu"))) expected.push_back(frame_id(f));
  ASSERT_FALSE(expected.empty()) << "shard 1 of 3 happens to own no frame; change kFrames";
  ASSERT_LT(expected.size(), static_cast<std::size_t>(kFrames));

  auto r = verify();
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_EQ(read_lines(missing), expected);
  for (const auto& id : expected) EXPECT_NE(r.out.find(id + "  cluster  missing"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(std::to_string(expected.size()) + " missing"), std::string::npos) << r.out;

  r = verify("--json");
  ASSERT_EQ(r.exit_code, 1);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["frames"], kFrames);
  EXPECT_EQ(j["cluster"]["missing"], expected.size());
  EXPECT_EQ(j["cluster"]["ok"], kFrames - static_cast<int>(expected.size()));
  EXPECT_EQ(j["problems"].size(), expected.size());
  EXPECT_EQ(j["ok"], false);

  // Running the missing shard computes exactly those frames; then everything verifies.
  ASSERT_EQ(cluster("--shard 1/3 --summary " + (dir / "s1.json").string()).exit_code, 0);
  EXPECT_EQ(nlohmann::json::parse(psa::read_file(dir / "s1.json"))["done"], expected.size());
  const std::string params_hash = nlohmann::json::parse(psa::read_file(dir / "s1.json"))["params_hash"];
  r = verify("--cluster-params-hash " + params_hash);
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("all 9 frames verified"), std::string::npos) << r.out;
  EXPECT_TRUE(read_lines(missing).empty());
  // A wrong expected hash makes every cache stale.
  r = verify("--cluster-params-hash 0123456789abcdef");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(read_lines(missing).size(), static_cast<std::size_t>(kFrames));
  EXPECT_NE(r.out.find("parameters changed"), std::string::npos) << r.out;
}

TEST_F(VerifyFixture, CorruptStaleAndDependencyProblemsAreReported) {
  ASSERT_EQ(cluster("").exit_code, 0);
  ASSERT_EQ(verify().exit_code, 0);

  // One flipped payload byte: the header still reads, only the full read catches it.
  const fs::path victim = clusters / (frame_id(2) + ".clu");
  std::string bytes = psa::read_file(victim);
  bytes[bytes.size() - 3] = static_cast<char>(bytes[bytes.size() - 3] ^ 0x10);
  psa::write_file_atomic(victim, bytes);
  // A source frame that changed after clustering.
  psa::data::write_kitti_bin(frame_file(ds, 5), small_scene(999));
  // One frame re-clustered with other parameters (the others outvote it).
  std::ofstream(dir / "one.txt") << frame_id(7) << "\n";
  ASSERT_EQ(cluster("--force --eps 0.45 --frames " + (dir / "one.txt").string()).exit_code, 0);

  auto r = verify();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(read_lines(missing), (std::vector<std::string>{frame_id(2), frame_id(5), frame_id(7)}));
  EXPECT_NE(r.out.find(frame_id(2) + "  cluster  corrupt"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(frame_id(5) + "  cluster  stale"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(frame_id(7) + "  cluster  stale"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("parameters changed"), std::string::npos) << r.out;

  // The list is a psa-cluster --frames file: re-running it (forced: the flipped byte leaves the header fresh)
  // with the usual parameters repairs everything.
  ASSERT_EQ(cluster("--force --frames " + missing.string()).exit_code, 0);
  r = verify();
  EXPECT_EQ(r.exit_code, 0) << r.out;

  // Box caches: one fitted to the current clusters, one recording another cluster cache, one absent.
  const fs::path boxes = dir / "boxes";
  for (int f : {0, 1}) {
    const auto clu = psa::cache::read_cluster_cache(clusters / (frame_id(f) + ".clu"));
    psa::cache::Provenance p;
    p.source = psa::file_identity(frame_file(ds, f));
    p.params_hash = 42;
    p.dependency_hash = f == 0 ? psa::cache::content_id(clu.header) : 7u;
    psa::cache::write_box_cache(boxes / (frame_id(f) + ".box"), clu.header.point_count, {}, p);
  }
  r = run_command(tool("psa-inspect") + " --verify " + ds.string() + " --clusters " + clusters.string() + " --boxes " + boxes.string() + " --json");
  EXPECT_EQ(r.exit_code, 1);
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["box"]["ok"], 1);
  EXPECT_EQ(j["box"]["stale"], 1);
  EXPECT_EQ(j["box"]["missing"], kFrames - 2);
  EXPECT_EQ(j["cluster"]["ok"], kFrames);
  bool dependency_reported = false;
  for (const auto& p : j["problems"])
    if (p["frame"] == frame_id(1)) dependency_reported = p["reason"].get<std::string>().find("cluster cache changed") != std::string::npos;
  EXPECT_TRUE(dependency_reported) << r.out;
}

TEST_F(VerifyFixture, UsageErrors) {
  auto r = run_command(tool("psa-inspect") + " --verify " + ds.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--clusters DIR and/or --boxes DIR"), std::string::npos) << r.err;
  EXPECT_EQ(run_command(tool("psa-inspect") + " --clusters " + clusters.string()).exit_code, 2);
  EXPECT_EQ(run_command(tool("psa-inspect") + " --verify " + ds.string() + " --clusters x --cluster-params-hash nothex").exit_code, 2);
  EXPECT_EQ(run_command(tool("psa-inspect")).exit_code, 2);
  // A dataset that does not exist is a runtime failure, not a pass.
  EXPECT_EQ(run_command(tool("psa-inspect") + " --verify " + (dir / "nope").string() + " --clusters x").exit_code, 1);
}

}  // namespace
