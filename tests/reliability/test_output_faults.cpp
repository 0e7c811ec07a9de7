// Output and input faults of the batch tools: an unwritable or full output folder gives a clear error and no
// partial file; a corrupted cache is detected and recomputed or reported, never silently used.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cache_header.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/error.hpp"
#include "reliability_env.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::reliability::complete_files;
using psa::reliability::temp_files;
using psa::test::run_command;
using psa::test::tool;

namespace {

constexpr int kFrames = 6;

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

void flip_byte(const fs::path& p, std::uint64_t offset) {
  std::string bytes = psa::read_file(p);
  ASSERT_LT(offset, bytes.size()) << p;
  bytes[offset] = static_cast<char>(bytes[offset] ^ 0x5a);
  psa::test::write_bytes(p, bytes);
}

nlohmann::json summary_of(const fs::path& p) { return nlohmann::json::parse(psa::read_file(p)); }

class OutputFaults : public testing::Test {
 protected:
  void SetUp() override {
    psa::reliability::make_dataset(ds(), 1, kFrames);
    auto r = run_command(cluster("-j 1 --out " + (d / "ref_clu").string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = run_command(fitboxes("-j 1 --clusters " + (d / "ref_clu").string() + " --out " + (d / "ref_box").string()));
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  fs::path ds() const { return d / "ds"; }
  std::string cluster(const std::string& args) const {
    return tool("psa-cluster") + " " + ds().string() + " -q " + args;
  }
  std::string fitboxes(const std::string& args) const {
    return tool("psa-fitboxes") + " " + ds().string() + " -q " + args;
  }
  // An output folder that cannot be written: read-only tmpfs as root (root ignores permission bits),
  // chmod 0555 otherwise. Empty `why_not` when set up.
  std::string make_unwritable(const fs::path& dir) {
    if (geteuid() != 0) {
      fs::create_directories(dir);
      fs::permissions(dir, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                               fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
      return {};
    }
    mount_ = std::make_unique<psa::reliability::TmpfsMount>(dir, "ro,size=64k");
    return mount_->ok() ? std::string() : "running as root and " + mount_->why_not();
  }

  psa::test::TempDir d;
  std::unique_ptr<psa::reliability::TmpfsMount> mount_;
};

}  // namespace

TEST_F(OutputFaults, UnwritableOutputFolderIsAClearErrorWithoutPartialFiles) {
  const fs::path clu = d / "ro_clu", box = d / "ro_box";
  const std::string why = make_unwritable(clu);
  if (!why.empty()) GTEST_SKIP() << "cannot make an unwritable folder: " << why;
  auto r = run_command(cluster("--out " + clu.string()));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, clu.string())) << r.err;
  EXPECT_TRUE(contains(r.err, "Read-only file system") || contains(r.err, "Permission denied")) << r.err;
  EXPECT_TRUE(complete_files(clu).empty());
  EXPECT_TRUE(temp_files(clu).empty());
  mount_.reset();
  const std::string why_box = make_unwritable(box);
  if (!why_box.empty()) GTEST_SKIP() << "cannot make an unwritable folder: " << why_box;
  r = run_command(fitboxes("--clusters " + (d / "ref_clu").string() + " --out " + box.string()));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, box.string())) << r.err;
  EXPECT_TRUE(complete_files(box).empty());
}

TEST_F(OutputFaults, FullDiskFailsFramesButLeavesOnlyCompleteCaches) {
  if (geteuid() != 0) GTEST_SKIP() << "a tiny tmpfs needs root";
  const fs::path clu = d / "full_clu";
  // Room for about two of the six caches (each ~10 KB; tmpfs counts whole 4 KiB pages).
  psa::reliability::TmpfsMount tiny(clu, "size=24k");
  if (!tiny.ok()) GTEST_SKIP() << "cannot mount a tmpfs: " << tiny.why_not();
  const auto r = run_command(cluster("-j 1 --out " + clu.string() + " --summary " + (d / "s.json").string()));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "No space left on device")) << r.err;
  const auto s = summary_of(d / "s.json");
  EXPECT_GT(s["failed"].get<int>(), 0) << s.dump();
  EXPECT_EQ(s["done"].get<int>() + s["failed"].get<int>(), kFrames) << s.dump();
  const auto reference = complete_files(d / "ref_clu");
  const auto written = complete_files(clu);
  EXPECT_EQ(written.size(), static_cast<std::size_t>(s["done"].get<int>()));
  for (const auto& [name, bytes] : written) {
    EXPECT_EQ(bytes, reference.at(name)) << name;
    EXPECT_NO_THROW(psa::cache::read_cluster_cache(clu / name)) << name;
  }
  EXPECT_TRUE(temp_files(clu).empty()) << "a failed write left its temporary behind";
}

TEST_F(OutputFaults, CorruptClusterCacheIsReportedByFitboxes) {
  const fs::path clu = d / "clu";
  fs::copy(d / "ref_clu", clu, fs::copy_options::recursive);
  const fs::path payload_flip = clu / "00/000001.clu", header_flip = clu / "00/000003.clu";
  flip_byte(payload_flip, fs::file_size(payload_flip) - 3);  // last label
  flip_byte(header_flip, 20);                                 // inside the fixed header
  const auto r = run_command(fitboxes("-j 2 --clusters " + clu.string() + " --out " + (d / "box").string() +
                                      " --summary " + (d / "s.json").string()));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "00/000001")) << r.err;
  EXPECT_TRUE(contains(r.err, "00/000003")) << r.err;
  EXPECT_TRUE(contains(r.err, "checksum")) << r.err;
  const auto s = summary_of(d / "s.json");
  EXPECT_EQ(s["failed"], 2);
  EXPECT_EQ(s["done"], kFrames - 2);
  // No boxes were fitted to the damaged clusters; the other frames equal the clean run.
  EXPECT_FALSE(fs::exists(d / "box/00/000001.box"));
  EXPECT_FALSE(fs::exists(d / "box/00/000003.box"));
  const auto reference = complete_files(d / "ref_box");
  for (const auto& [name, bytes] : complete_files(d / "box")) EXPECT_EQ(bytes, reference.at(name)) << name;
}

TEST_F(OutputFaults, DamagedClusterCacheIsRecomputedOnRerun) {
  const fs::path clu = d / "clu";
  fs::copy(d / "ref_clu", clu, fs::copy_options::recursive);
  flip_byte(clu / "00/000000.clu", 30);                                  // header: checksum fails
  psa::test::write_bytes(clu / "00/000002.clu", psa::read_file(clu / "00/000002.clu").substr(0, 100));  // cut short
  psa::test::write_bytes(clu / "00/000004.clu", "");                    // empty
  const auto r = run_command(cluster("-j 2 --out " + clu.string() + " --summary " + (d / "s.json").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto s = summary_of(d / "s.json");
  EXPECT_EQ(s["done"], 3) << s.dump();
  EXPECT_EQ(s["skipped"], kFrames - 3) << s.dump();
  EXPECT_EQ(complete_files(clu), complete_files(d / "ref_clu"));
}

TEST_F(OutputFaults, PayloadFlipSurvivesResumeButNotTheNextStage) {
  // Documented trade-off of the header-only resume check (freshness.hpp): a payload bit flip is not seen by a
  // psa-cluster re-run, so it keeps the cache; the first full read, psa-fitboxes, refuses it, and --force
  // repairs it. This pins that behaviour: if the resume check starts verifying payloads, update this test.
  const fs::path clu = d / "clu";
  fs::copy(d / "ref_clu", clu, fs::copy_options::recursive);
  const fs::path victim = clu / "00/000005.clu";
  flip_byte(victim, fs::file_size(victim) - 1);
  auto r = run_command(cluster("-j 2 --out " + clu.string() + " --summary " + (d / "s.json").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(summary_of(d / "s.json")["skipped"], kFrames);
  EXPECT_THROW(psa::cache::read_cluster_cache(victim), psa::Error);
  r = run_command(fitboxes("--clusters " + clu.string() + " --out " + (d / "box").string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "00/000005") && contains(r.err, "payload checksum")) << r.err;
  EXPECT_FALSE(fs::exists(d / "box/00/000005.box"));
  r = run_command(cluster("-j 2 --force --out " + clu.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(complete_files(clu), complete_files(d / "ref_clu"));
}

TEST_F(OutputFaults, DamagedBoxCacheIsRecomputedOnRerun) {
  const fs::path box = d / "box";
  fs::copy(d / "ref_box", box, fs::copy_options::recursive);
  flip_byte(box / "00/000001.box", 9);  // format version
  psa::test::write_bytes(box / "00/000002.box", psa::read_file(box / "00/000002.box").substr(0, 130));
  const auto r = run_command(fitboxes("-j 2 --clusters " + (d / "ref_clu").string() + " --out " + box.string() +
                                      " --summary " + (d / "s.json").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(summary_of(d / "s.json")["done"], 2);
  EXPECT_EQ(complete_files(box), complete_files(d / "ref_box"));
}

TEST_F(OutputFaults, ReclusteredFrameMakesItsBoxesStale) {
  // A box cache fitted to other clusters of the frame must not be kept: its dependency hash no longer matches.
  const fs::path clu = d / "clu", box = d / "box";
  fs::copy(d / "ref_clu", clu, fs::copy_options::recursive);
  fs::copy(d / "ref_box", box, fs::copy_options::recursive);
  auto r = run_command(cluster("-j 2 --force --eps 0.5 --out " + clu.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_command(fitboxes("-j 2 --clusters " + clu.string() + " --out " + box.string() + " --summary " +
                           (d / "s.json").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(summary_of(d / "s.json")["done"], kFrames);
  for (const auto& [name, bytes] : complete_files(box)) {
    const auto bc = psa::cache::read_box_cache(box / name);
    const auto cc = psa::cache::read_cluster_cache(clu / fs::path(name).replace_extension(".clu"));
    EXPECT_EQ(bc.header.provenance.dependency_hash, psa::cache::content_id(cc.header)) << name;
  }
}
