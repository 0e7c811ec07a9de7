// SIGKILL psa-cluster and psa-fitboxes at seeded random moments of a batch run (>= 20 landed kills per tool),
// resume, and check: every cache on disk verifies and equals the uninterrupted run's byte for byte, nothing is
// lost or duplicated, and no atomic-write temporary survives the final run.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "reliability_env.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::reliability::complete_files;
using psa::reliability::temp_files;
using psa::test::run_command;
using psa::test::tool;

namespace {

constexpr int kSequences = 2;
constexpr int kFramesPerSequence = 30;
constexpr std::size_t kFrames = kSequences * kFramesPerSequence;
constexpr int kWantedKills = 20;
constexpr int kMaxAttempts = 80;

// One dataset and one set of reference outputs for the whole suite: generating them is most of the cost.
class KillResume : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new psa::test::TempDir;
    psa::reliability::make_dataset(ds(), kSequences, kFramesPerSequence);
    auto r = run_command(tool("psa-cluster") + " " + ds().string() + " -q -j 1 --out " + ref_clu().string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = run_command(tool("psa-fitboxes") + " " + ds().string() + " -q -j 1 --clusters " + ref_clu().string() +
                    " --out " + ref_box().string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path ds() { return *dir_ / "ds"; }
  static fs::path ref_clu() { return *dir_ / "ref_clu"; }
  static fs::path ref_box() { return *dir_ / "ref_box"; }

  struct Campaign {
    int landed = 0;       // kills that interrupted a running process
    int attempts = 0;     // processes started
    int mid_batch = 0;    // landed kills after the process had written some, but not all, of its outputs
    int temporaries = 0;  // kills that left an atomic-write temporary behind (the cleanup case)
  };

  // Starts `args` over and over, SIGKILLs it after a seeded random delay, and checks the output folder after
  // every kill with `verify`. Between attempts a random share of the finished outputs is deleted so that
  // there is always work left for the next kill to interrupt.
  static Campaign kill_campaign(const std::function<std::vector<std::string>(int attempt)>& args, const fs::path& out,
                                const std::map<std::string, std::string>& reference,
                                const std::function<void(const fs::path&)>& verify, unsigned seed,
                                double full_run_ms) {
    Campaign c;
    std::mt19937 rng(seed);
    while (c.landed < kWantedKills && c.attempts < kMaxAttempts) {
      const auto present = complete_files(out);
      if (present.size() == reference.size()) {
        std::bernoulli_distribution drop(0.4);
        for (const auto& [name, bytes] : present)
          if (drop(rng)) fs::remove(out / name);
      }
      const std::size_t before = complete_files(out).size();
      const pid_t pid = psa::reliability::spawn(args(c.attempts));
      ++c.attempts;
      if (c.attempts % 2 == 1 && before + 1 < reference.size()) {
        // Odd attempts: right after a seeded random number of new outputs has appeared, so these kills land
        // mid-batch (between, or in the middle of, cache writes) however slow the machine is today.
        std::uniform_int_distribution<std::size_t> wanted(before + 1, reference.size() - 1);
        psa::reliability::wait_for_outputs(pid, out, wanted(rng), static_cast<int>(20 * full_run_ms) + 2000);
      } else {
        // Even attempts: at a random moment of a typical run, so kills also hit start-up, dataset discovery
        // and the final summary.
        std::uniform_real_distribution<double> delay_ms(0.0, full_run_ms);
        std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(1000 * delay_ms(rng))));
      }
      const bool landed = psa::reliability::kill_and_reap(pid);
      c.landed += landed;
      const auto after = complete_files(out);
      if (landed && after.size() > before && after.size() < reference.size()) ++c.mid_batch;
      c.temporaries += !temp_files(out).empty();
      for (const auto& [name, bytes] : after) {
        if (!reference.count(name)) {
          ADD_FAILURE() << "unexpected output " << name << " after kill " << c.attempts;
          continue;
        }
        EXPECT_EQ(bytes, reference.at(name)) << name << " differs from the uninterrupted run after kill " << c.attempts;
        EXPECT_NO_THROW(verify(out / name)) << name;
      }
    }
    return c;
  }

  static double wall_ms(const std::string& command) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = run_command(command);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  // The final, uninterrupted resume: nothing lost, nothing duplicated, no temporaries, byte-equal outputs.
  static void finish_and_compare(const std::string& command, const fs::path& out,
                                 const std::map<std::string, std::string>& reference) {
    const fs::path summary = out.parent_path() / (out.filename().string() + ".summary.json");
    const auto r = run_command(command + " --summary " + summary.string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto s = nlohmann::json::parse(psa::read_file(summary));
    EXPECT_EQ(s["failed"], 0);
    EXPECT_EQ(s["done"].get<std::size_t>() + s["skipped"].get<std::size_t>(), kFrames) << s.dump();
    EXPECT_EQ(temp_files(out), std::vector<std::string>{}) << "atomic-write temporaries left behind";
    EXPECT_EQ(complete_files(out), reference);
  }

  static psa::test::TempDir* dir_;
};

psa::test::TempDir* KillResume::dir_ = nullptr;

}  // namespace

TEST_F(KillResume, PsaClusterSurvivesTwentyKills) {
  const auto reference = complete_files(ref_clu());
  ASSERT_EQ(reference.size(), kFrames);
  const fs::path out = *dir_ / "clu";
  const std::string exe = tool("psa-cluster");
  const double full_ms = wall_ms(exe + " " + ds().string() + " -q -j 2 --out " + (*dir_ / "timing_clu").string());
  const auto c = kill_campaign(
      [&](int attempt) {
        return std::vector<std::string>{exe, ds().string(), "-q", "-j", attempt % 2 ? "2" : "1", "--out", out.string()};
      },
      out, reference, [](const fs::path& p) { psa::cache::read_cluster_cache(p); }, 20260101u, full_ms);
  EXPECT_GE(c.landed, kWantedKills) << c.attempts << " attempts";
  EXPECT_GE(c.mid_batch, kWantedKills / 4) << "too few kills landed mid-batch to test anything";
  finish_and_compare(exe + " " + ds().string() + " -q -j 2 --out " + out.string(), out, reference);
  std::printf("psa-cluster: %d kills landed in %d runs, %d of them mid-batch, %d left temporaries (full run %.0f ms)\n",
              c.landed, c.attempts, c.mid_batch, c.temporaries, full_ms);
}

TEST_F(KillResume, PsaFitboxesSurvivesTwentyKills) {
  const auto reference = complete_files(ref_box());
  ASSERT_EQ(reference.size(), kFrames);
  const fs::path out = *dir_ / "box";
  const std::string exe = tool("psa-fitboxes");
  const double full_ms = wall_ms(exe + " " + ds().string() + " -q -j 2 --clusters " + ref_clu().string() + " --out " +
                                 (*dir_ / "timing_box").string());
  const auto c = kill_campaign(
      [&](int attempt) {
        return std::vector<std::string>{exe,     ds().string(), "-q", "-j", attempt % 2 ? "2" : "1", "--clusters",
                                        ref_clu().string(), "--out", out.string()};
      },
      out, reference, [](const fs::path& p) { psa::cache::read_box_cache(p); }, 20260202u, full_ms);
  EXPECT_GE(c.landed, kWantedKills) << c.attempts << " attempts";
  EXPECT_GE(c.mid_batch, kWantedKills / 4) << "too few kills landed mid-batch to test anything";
  finish_and_compare(exe + " " + ds().string() + " -q -j 2 --clusters " + ref_clu().string() + " --out " + out.string(),
                     out, reference);
  std::printf("psa-fitboxes: %d kills landed in %d runs, %d of them mid-batch, %d left temporaries (full run %.0f ms)\n",
              c.landed, c.attempts, c.mid_batch, c.temporaries, full_ms);
}

TEST_F(KillResume, ClusterKillsThenBoxesFromTheResumedCaches) {
  // The box caches record their cluster cache's content id: boxes fitted after a killed-and-resumed
  // clustering must equal boxes fitted after an uninterrupted one.
  const fs::path clu = *dir_ / "clu2", box = *dir_ / "box2";
  const std::string exe = tool("psa-cluster");
  for (int k = 0; k < 3; ++k) {
    const pid_t pid = psa::reliability::spawn({exe, ds().string(), "-q", "-j", "2", "--out", clu.string()});
    std::this_thread::sleep_for(std::chrono::milliseconds(40 + 60 * k));
    psa::reliability::kill_and_reap(pid);
  }
  auto r = run_command(exe + " " + ds().string() + " -q -j 2 --out " + clu.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_command(tool("psa-fitboxes") + " " + ds().string() + " -q -j 2 --clusters " + clu.string() + " --out " +
                  box.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(complete_files(box), complete_files(ref_box()));
}
