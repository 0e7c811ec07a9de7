// Byte-identical caches from psa-cluster and psa-fitboxes for any --jobs (1, 2, 3), any shard split (1/1, two
// shards, three shards) and from run to run. (psa-synth's --jobs determinism is tested in tests/synth.)
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>

#include "psa/common/cache/box_cache.hpp"
#include "reliability_env.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::read_tree;
using psa::test::run_command;
using psa::test::tool;

namespace {

class Determinism : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new psa::test::TempDir;
    // Two sequences of unequal length, so shards split sequences unevenly.
    psa::reliability::make_dataset(*dir_ / "ds", 1, 5);
    psa::reliability::make_dataset(*dir_ / "ds2", 1, 4);
    fs::rename(*dir_ / "ds2/sequences/00", *dir_ / "ds/sequences/07");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path ds() { return *dir_ / "ds"; }

  // Output tree of one tool run into a fresh folder `name`.
  static std::map<std::string, std::string> run(const std::string& tool_name, const std::string& args,
                                                const std::string& name) {
    const fs::path out = *dir_ / name;
    const auto r = run_command(tool(tool_name) + " " + ds().string() + " -q " + args + " --out " + out.string());
    EXPECT_EQ(r.exit_code, 0) << tool_name << " " << args << ": " << r.err;
    return read_tree(out);
  }

  // The union of `shards` shard runs; every file must come from exactly one shard.
  static std::map<std::string, std::string> sharded(const std::string& tool_name, const std::string& args, int shards,
                                                    const std::string& name) {
    std::map<std::string, std::string> all;
    for (int s = 0; s < shards; ++s) {
      const std::string shard = std::to_string(s) + "/" + std::to_string(shards);
      for (auto& [file, bytes] : run(tool_name, args + " --shard " + shard, name + "_" + std::to_string(s))) {
        EXPECT_FALSE(all.count(file)) << file << " written by two shards";
        all[file] = std::move(bytes);
      }
    }
    return all;
  }

  static psa::test::TempDir* dir_;
};

psa::test::TempDir* Determinism::dir_ = nullptr;

}  // namespace

TEST_F(Determinism, ClusterCachesIgnoreJobsShardsAndRuns) {
  const auto reference = run("psa-cluster", "-j 1", "clu_j1");
  ASSERT_EQ(reference.size(), 9u);
  EXPECT_EQ(run("psa-cluster", "-j 1", "clu_j1_again"), reference) << "run to run";
  EXPECT_EQ(run("psa-cluster", "-j 2", "clu_j2"), reference) << "--jobs 2";
  EXPECT_EQ(run("psa-cluster", "-j 3", "clu_j3"), reference) << "--jobs 3";
  EXPECT_EQ(sharded("psa-cluster", "-j 1", 1, "clu_s1"), reference) << "--shard 0/1";
  EXPECT_EQ(sharded("psa-cluster", "-j 2", 2, "clu_s2"), reference) << "two shards";
  EXPECT_EQ(sharded("psa-cluster", "-j 3", 3, "clu_s3"), reference) << "three shards";
}

TEST_F(Determinism, BoxCachesIgnoreJobsShardsAndRuns) {
  const fs::path clusters = *dir_ / "clusters";
  auto r = run_command(tool("psa-cluster") + " " + ds().string() + " -q --out " + clusters.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string args = "--clusters " + clusters.string();
  const auto reference = run("psa-fitboxes", args + " -j 1", "box_j1");
  ASSERT_EQ(reference.size(), 9u);
  // The boxes must be non-trivial for the comparison to mean something.
  std::size_t accepted = 0;
  for (const auto& [name, bytes] : reference)
    for (const auto& b : psa::cache::read_box_cache(*dir_ / "box_j1" / name).boxes) accepted += b.accepted();
  EXPECT_GT(accepted, 9u);
  EXPECT_EQ(run("psa-fitboxes", args + " -j 1", "box_j1_again"), reference) << "run to run";
  EXPECT_EQ(run("psa-fitboxes", args + " -j 2", "box_j2"), reference) << "--jobs 2";
  EXPECT_EQ(run("psa-fitboxes", args + " -j 3", "box_j3"), reference) << "--jobs 3";
  EXPECT_EQ(sharded("psa-fitboxes", args + " -j 1", 1, "box_s1"), reference) << "--shard 0/1";
  EXPECT_EQ(sharded("psa-fitboxes", args + " -j 2", 2, "box_s2"), reference) << "two shards";
  EXPECT_EQ(sharded("psa-fitboxes", args + " -j 3", 3, "box_s3"), reference) << "three shards";
}
