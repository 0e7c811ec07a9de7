// End-to-end tests of psa-cluster (and psa-ground) on small generated SemanticKITTI-layout datasets.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <thread>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::tool;

namespace {

// A ground plane sampled like a spinning LiDAR plus a few box-shaped objects; deterministic per seed.
psa::PointCloud scene(unsigned seed, int objects = 6) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  psa::PointCloud c;
  for (float r = 3.f; r < 40.f; r *= 1.04f)
    for (int a = 0; a < 720; a += 2) {
      const float t = a * 3.14159265f / 360.f;
      c.push_back(r * std::cos(t), r * std::sin(t), -1.73f + 0.01f * u(rng), 0.3f);
    }
  for (int k = 0; k < objects; ++k) {
    const float cx = 6.f + 3.f * k, cy = (k % 2 ? 4.f : -4.f) + u(rng);
    for (int i = 0; i < 400; ++i) c.push_back(cx + 0.8f * u(rng), cy + 0.8f * u(rng), -1.0f + 0.6f * u(rng), 0.5f);
  }
  return c;
}

void make_dataset(const fs::path& root, int frames, int seq = 0) {
  char s[8];
  std::snprintf(s, sizeof s, "%02d", seq);
  for (int f = 0; f < frames; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.bin", f);
    psa::data::write_kitti_bin(root / "sequences" / s / "velodyne" / name, scene(100 * seq + f));
  }
}

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(psa::read_file(p)); }

}  // namespace

TEST(PsaCluster, RunsResumesAndIsDeterministic) {
  psa::test::TempDir d;
  make_dataset(d / "ds", 6);
  const std::string base = tool("psa-cluster") + " " + (d / "ds").string() + " -q ";
  auto r = run_command(base + "--out " + (d / "a").string() + " -j 1 --summary " + (d / "s1.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto s1 = read_json(d / "s1.json");
  EXPECT_EQ(s1["done"], 6);
  EXPECT_EQ(s1["failed"], 0);
  const auto a = psa::test::read_tree(d / "a");
  ASSERT_EQ(a.size(), 6u);
  ASSERT_TRUE(a.count("00/000000.clu"));
  // Every cache verifies, has the frame's point count, and the objects came out as clusters.
  for (int f = 0; f < 6; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "00/%06d.clu", f);
    const auto cc = psa::cache::read_cluster_cache(d / "a" / name);
    EXPECT_EQ(cc.labels.size(), scene(f).size());
    EXPECT_GE(cc.counts.clusters, 5u);
    EXPECT_GT(cc.counts.ground, cc.labels.size() / 2);
  }
  // Second run: everything up to date.
  r = run_command(base + "--out " + (d / "a").string() + " --summary " + (d / "s2.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_json(d / "s2.json")["skipped"], 6);
  // Two jobs and --force: byte-identical caches.
  r = run_command(base + "--out " + (d / "b").string() + " -j 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(psa::test::read_tree(d / "b"), a);
  r = run_command(base + "--out " + (d / "a").string() + " --force --summary " + (d / "s3.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_json(d / "s3.json")["done"], 6);
  EXPECT_EQ(psa::test::read_tree(d / "a"), a);
  // Changing a parameter makes every cache stale.
  r = run_command(base + "--out " + (d / "a").string() + " --eps 0.4 --summary " + (d / "s4.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_json(d / "s4.json")["done"], 6);
}

TEST(PsaCluster, ShardsCoverEveryFrameOnce) {
  psa::test::TempDir d;
  make_dataset(d / "ds", 5, 0);
  make_dataset(d / "ds", 4, 3);
  std::map<std::string, int> seen;
  for (int s = 0; s < 3; ++s) {
    const fs::path out = d / ("shard" + std::to_string(s));
    auto r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " -q --out " + out.string() + " --shard " +
                         std::to_string(s) + "/3");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    for (const auto& [name, bytes] : psa::test::read_tree(out)) ++seen[name];
  }
  EXPECT_EQ(seen.size(), 9u);
  for (const auto& [name, count] : seen) EXPECT_EQ(count, 1) << name;
  auto r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " --out x --shard 3/3");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--shard expects I/N"), std::string::npos) << r.err;
}

TEST(PsaCluster, BadFrameIsReportedOthersProcessed) {
  psa::test::TempDir d;
  make_dataset(d / "ds", 3);
  // Truncate frame 1 to a size that is not a multiple of 16 bytes.
  const fs::path bad = d / "ds/sequences/00/velodyne/000001.bin";
  std::string bytes = psa::read_file(bad);
  psa::test::write_bytes(bad, bytes.substr(0, 1001));
  auto r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " -q --out " + (d / "c").string() +
                       " --summary " + (d / "s.json").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("000001.bin"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("00/000001"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not a multiple of 16"), std::string::npos) << r.err;
  const auto s = read_json(d / "s.json");
  EXPECT_EQ(s["done"], 2);
  EXPECT_EQ(s["failed"], 1);
  EXPECT_EQ(s["failed_frames"][0]["frame"], "00/000001");
  EXPECT_TRUE(fs::exists(d / "c/00/000000.clu"));
  EXPECT_FALSE(fs::exists(d / "c/00/000001.clu"));
  for (const auto& e : fs::recursive_directory_iterator(d / "c")) EXPECT_FALSE(psa::is_atomic_temp_name(e.path()));
}

TEST(PsaCluster, NanPointsBecomeNoise) {
  psa::test::TempDir d;
  auto c = scene(7);
  c.push_back(std::numeric_limits<float>::quiet_NaN(), 0, 0, 0);
  c.push_back(0, 0, 0, 0);  // a no-return row
  psa::data::write_kitti_bin(d / "ds/sequences/00/velodyne/000000.bin", c);
  auto r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " -q --out " + (d / "c").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto cc = psa::cache::read_cluster_cache(d / "c/00/000000.clu");
  EXPECT_EQ(cc.labels[c.size() - 2], -1);
  EXPECT_EQ(cc.labels[c.size() - 1], -1);
}

TEST(PsaCluster, UsageErrors) {
  psa::test::TempDir d;
  make_dataset(d / "ds", 1);
  auto r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " --out " + (d / "c").string() +
                       " --set cluster.epss=0.3");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown config key 'cluster.epss'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("cluster.eps"), std::string::npos) << r.err;
  r = run_command(tool("psa-cluster") + " " + (d / "missing").string() + " --out " + (d / "c").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing"), std::string::npos) << r.err;
  r = run_command(tool("psa-cluster") + " --version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("psa-ssl"), std::string::npos);
}

TEST(PsaCluster, KillAndResumeLeavesNoCorruptCache) {
  psa::test::TempDir d;
  const int frames = 40;
  make_dataset(d / "ds", frames);
  auto r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " -q -j 1 --out " + (d / "ref").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto reference = psa::test::read_tree(d / "ref");
  ASSERT_EQ(reference.size(), static_cast<std::size_t>(frames));
  const fs::path out = d / "run";
  std::mt19937 rng(11);
  bool interrupted_midway = false;
  for (int attempt = 0; attempt < 3; ++attempt) {
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string exe = tool("psa-cluster");
      execl(exe.c_str(), exe.c_str(), (d / "ds").c_str(), "-q", "-j", "1", "--out", out.c_str(),
            static_cast<char*>(nullptr));
      _exit(127);
    }
    // Let it write a few caches, then SIGKILL it at a random moment.
    std::this_thread::sleep_for(std::chrono::milliseconds(150 + rng() % 400));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    // Whatever exists now must be a complete, verifiable cache.
    std::size_t complete = 0;
    for (const auto& [name, bytes] : psa::test::read_tree(out)) {
      if (psa::is_atomic_temp_name(name)) continue;
      ++complete;
      EXPECT_NO_THROW(psa::cache::read_cluster_cache(out / name)) << name;
      EXPECT_EQ(bytes, reference.at(name)) << name;
    }
    if (complete < static_cast<std::size_t>(frames)) interrupted_midway = true;
  }
  EXPECT_TRUE(interrupted_midway) << "no kill landed before the run finished; the test checked nothing";
  r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " -q -j 2 --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto after = psa::test::read_tree(out);
  for (auto it = after.begin(); it != after.end();)
    it = psa::is_atomic_temp_name(it->first) ? after.erase(it) : std::next(it);
  EXPECT_EQ(after, reference);
}

TEST(PsaGround, EvaluatesRealFrameAgainstReference) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  const auto oracle = *psa::test::shared_dir() / "reference/oracle";
  auto r = run_command(tool("psa-ground") + " " + bin.string() + " --eval --json --reference " + oracle.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto first = nlohmann::json::parse(r.out.substr(0, r.out.find('\n')));
  EXPECT_EQ(first["points"], 124668);
  EXPECT_GT(first["strict"]["F1"].get<double>(), 0.95);
  EXPECT_GT(first["agreement"].get<double>(), 0.99);
  psa::test::TempDir d;
  psa::test::write_bytes(d / "bad.bin", "123");
  r = run_command(tool("psa-ground") + " " + (d / "bad.bin").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.bin"), std::string::npos) << r.err;
}

TEST(PsaCluster, StatefulGroundResumesToTheSameCaches) {
  psa::test::TempDir d;
  make_dataset(d / "ds", 5, 0);
  make_dataset(d / "ds", 4, 1);
  const std::string base = tool("psa-cluster") + " " + (d / "ds").string() + " -q --ground-stateful ";
  auto r = run_command(base + "--out " + (d / "a").string() + " -j 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto full = psa::test::read_tree(d / "a");
  ASSERT_EQ(full.size(), 9u);
  // The state matters: later frames of a sequence get other ground labels than with a fresh estimator.
  r = run_command(tool("psa-cluster") + " " + (d / "ds").string() + " -q --out " + (d / "s").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  int differing = 0;
  for (const char* f : {"00/000002.clu", "00/000003.clu", "00/000004.clu", "01/000001.clu", "01/000003.clu"})
    differing += psa::cache::read_cluster_cache(d / "s" / f).labels != psa::cache::read_cluster_cache(d / "a" / f).labels;
  ASSERT_GT(differing, 0) << "stateful and stateless runs agree: the resume check below would prove nothing";
  // Remove some caches in the middle of each sequence and resume: the estimator must still see the skipped
  // frames, so the recomputed caches equal the uninterrupted run.
  fs::remove(d / "a/00/000002.clu");
  fs::remove(d / "a/00/000003.clu");
  fs::remove(d / "a/01/000001.clu");
  r = run_command(base + "--out " + (d / "a").string() + " -j 1 --summary " + (d / "sum.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_json(d / "sum.json")["done"], 3);
  EXPECT_EQ(psa::test::read_tree(d / "a"), full);
}
