// psa-train under faults and repetition (docs/reliability.md): SIGKILLed at seeded random moments (>= 20 landed
// kills) and resumed each time, a run must end with the same log, checkpoints and exported backbone, byte for byte,
// as an uninterrupted one; after every kill each checkpoint on disk reads and equals the uninterrupted run's, and the
// log holds each step once with the uninterrupted run's values. Runs are also byte-identical run to run and for any
// number of loader workers.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "psa/trainer/train/training_state.hpp"
#include "reliability_env.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::reliability::complete_files;
using psa::reliability::temp_files;

namespace {

constexpr int kSteps = 20;
constexpr int kWantedKills = 20;
constexpr int kMaxAttempts = 90;

// Tiny and quick: every second step is checkpointed and every checkpoint kept, so each one can be compared with the
// uninterrupted run's.
const char* kConfig = R"(method: psa-sc
backbone: tiny
model:
  queue_size: 128
data:
  max_voxels: 2000
optim:
  batch_size: 2
  max_steps: 20
run:
  workers: 1
  threads: 1
  checkpoint_every: 2
  keep_checkpoints: 0
)";

// The log fields that must not depend on interruptions (timings do).
const char* kDeterministicFields[] = {"step",     "epoch",   "batch",       "lr",          "loss",     "loss_contrastive",
                                      "loss_box", "accuracy", "grad_norm", "voxels_query", "voxels_key", "clusters"};

std::size_t count_lines(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) return 0;
  std::size_t n = 0;
  for (const char c : psa::read_file(file)) n += c == '\n';
  return n;
}

// Polls until `file` has `lines` complete lines or `pid` exits or `max_ms` passes; true while `pid` still runs.
bool wait_for_lines(pid_t pid, const fs::path& file, std::size_t lines, int max_ms) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(max_ms);
  while (std::chrono::steady_clock::now() < until) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return false;  // reaped here; kill_and_reap then sees no SIGKILL
    if (count_lines(file) >= lines) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

// The newest step-N.ckpt of a run folder (0 if none): where a resume restarts at the latest.
int newest_checkpoint_step(const fs::path& run) {
  int newest = 0;
  std::error_code ec;
  if (!fs::is_directory(run / "checkpoints", ec)) return 0;
  for (const auto& e : fs::directory_iterator(run / "checkpoints")) {
    int step = 0;
    if (!psa::is_atomic_temp_name(e.path()) && std::sscanf(e.path().filename().c_str(), "step-%d.ckpt", &step) == 1)
      newest = std::max(newest, step);
  }
  return newest;
}

class TrainFaults : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    tmp_ = std::make_unique<psa::test::TempDir>();
    const auto run = [](const std::string& command) {
      const auto r = psa::test::run_command(command);
      ASSERT_EQ(r.exit_code, 0) << command << "\n" << r.err;
    };
    run(psa::test::tool("psa-synth") + " --out " + (*tmp_ / "synth").string() +
        " --sequences 1 --frames 4 --sensor v32 --seed 5 -q");
    run(psa::test::tool("psa-cluster") + " " + (*tmp_ / "synth").string() + " --out " + (*tmp_ / "clusters").string() +
        " -q");
    run(psa::test::tool("psa-fitboxes") + " " + (*tmp_ / "synth").string() + " --clusters " +
        (*tmp_ / "clusters").string() + " --out " + (*tmp_ / "boxes").string() + " -q");
    psa::test::write_bytes(*tmp_ / "tiny.yaml", kConfig);
    const auto t0 = std::chrono::steady_clock::now();
    run(command(reference(), false));
    full_run_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  static void TearDownTestSuite() { tmp_.reset(); }

  static fs::path reference() { return *tmp_ / "reference"; }

  static std::vector<std::string> args(const fs::path& out, bool resume, const std::string& workers = "1") {
    std::vector<std::string> a = {psa::test::tool("psa-train"),
                                  "-q",
                                  "--config",
                                  (*tmp_ / "tiny.yaml").string(),
                                  "--dataset",
                                  (*tmp_ / "synth").string(),
                                  "--clusters",
                                  (*tmp_ / "clusters").string(),
                                  "--boxes",
                                  (*tmp_ / "boxes").string(),
                                  "--out",
                                  out.string(),
                                  "--set",
                                  "run.workers=" + workers};
    if (resume) a.push_back("--resume");
    return a;
  }
  static std::string command(const fs::path& out, bool resume, const std::string& workers = "1") {
    std::string c;
    for (const auto& a : args(out, resume, workers)) c += a + " ";
    return c;
  }

  // Checks a run folder against the reference after a kill: every complete checkpoint reads and equals the
  // reference's file of that name (last.ckpt equals the reference checkpoint of its step), and the log holds steps
  // 1..n once each with the reference's values.
  static void expect_consistent(const fs::path& run, int attempt) {
    const auto ref_files = complete_files(reference());
    for (const auto& [name, bytes] : complete_files(run / "checkpoints")) {
      const fs::path file = run / "checkpoints" / name;
      psa::trainer::train::TrainingStateInfo info;
      ASSERT_NO_THROW(info = psa::trainer::train::read_training_state_info(file)) << name << " after kill " << attempt;
      char expected[64];
      std::snprintf(expected, sizeof expected, "checkpoints/step-%08lld.ckpt", static_cast<long long>(info.step));
      ASSERT_TRUE(ref_files.count(expected)) << name << " is at step " << info.step;
      EXPECT_TRUE(bytes == ref_files.at(expected)) << name << " differs from the uninterrupted run after kill " << attempt;
    }
    const auto log = psa::trainer::train::JsonlLog::read(run / "log.jsonl");
    const auto ref_log = psa::trainer::train::JsonlLog::read(reference() / "log.jsonl");
    ASSERT_LE(log.size(), ref_log.size()) << "after kill " << attempt;
    for (std::size_t i = 0; i < log.size(); ++i) {
      ASSERT_EQ(log[i]["step"], static_cast<int>(i + 1)) << "log line " << i + 1 << " after kill " << attempt;
      for (const char* key : kDeterministicFields)
        EXPECT_EQ(log[i][key], ref_log[i][key]) << key << " of step " << i + 1 << " after kill " << attempt;
    }
  }

  // A finished run folder equals the reference: log (deterministic fields), every checkpoint, the backbone and
  // the configuration, byte for byte; no temporaries.
  static void expect_equal_to_reference(const fs::path& run, bool same_config = true) {
    auto got = complete_files(run), want = complete_files(reference());
    for (auto* files : {&got, &want}) {
      files->erase("log.jsonl");
      files->erase("lock");
      if (!same_config) files->erase("config.yaml");
    }
    EXPECT_EQ(temp_files(run), std::vector<std::string>{}) << "atomic-write temporaries left in " << run;
    ASSERT_EQ(got.size(), want.size());
    for (const auto& [name, bytes] : want) {
      ASSERT_TRUE(got.count(name)) << name << " missing from " << run;
      EXPECT_TRUE(got.at(name) == bytes) << name << " differs from the uninterrupted run";
    }
    const auto log = psa::trainer::train::JsonlLog::read(run / "log.jsonl");
    const auto ref_log = psa::trainer::train::JsonlLog::read(reference() / "log.jsonl");
    ASSERT_EQ(log.size(), ref_log.size());
    for (std::size_t i = 0; i < log.size(); ++i)
      for (const char* key : kDeterministicFields) EXPECT_EQ(log[i][key], ref_log[i][key]) << key << " of step " << i + 1;
  }

  static std::unique_ptr<psa::test::TempDir> tmp_;
  static double full_run_ms_;
};
std::unique_ptr<psa::test::TempDir> TrainFaults::tmp_;
double TrainFaults::full_run_ms_ = 0;

TEST_F(TrainFaults, ReferenceRunIsComplete) {
  const auto files = complete_files(reference());
  EXPECT_TRUE(files.count("backbone.pt"));
  EXPECT_TRUE(files.count("checkpoints/last.ckpt"));
  EXPECT_EQ(psa::trainer::train::JsonlLog::read(reference() / "log.jsonl").size(), static_cast<std::size_t>(kSteps));
  for (int step = 2; step <= kSteps; step += 2) {
    char name[64];
    std::snprintf(name, sizeof name, "checkpoints/step-%08d.ckpt", step);
    EXPECT_TRUE(files.count(name)) << name;
  }
}

TEST_F(TrainFaults, RunToRunAndAnyWorkerCountGiveIdenticalBytes) {
  const fs::path again = *tmp_ / "again", no_workers = *tmp_ / "workers0", three_workers = *tmp_ / "workers3";
  for (const auto& [dir, workers] : {std::pair{again, "1"}, std::pair{no_workers, "0"}, std::pair{three_workers, "3"}}) {
    const auto r = psa::test::run_command(command(dir, false, workers));
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  expect_equal_to_reference(again);
  expect_equal_to_reference(no_workers, false);  // config.yaml records run.workers
  expect_equal_to_reference(three_workers, false);
}

TEST_F(TrainFaults, SurvivesTwentyKillsBitForBit) {
  std::mt19937 rng(20261212u);
  int landed = 0, attempts = 0, rounds = 0, mid_step = 0;
  fs::path run = *tmp_ / "killed-0";
  while (landed < kWantedKills && attempts < kMaxAttempts) {
    const int resume_at = newest_checkpoint_step(run);
    const pid_t pid = psa::reliability::spawn(args(run, true));
    ++attempts;
    bool running = true;
    if (attempts % 2 == 1) {
      // Odd attempts: once a seeded random number of steps beyond the resume point are logged, so the kill lands in
      // training (mid-step, in a checkpoint write, between steps) however slow the machine is today.
      std::uniform_int_distribution<int> ahead(1, 4);
      const int target = std::min(resume_at + ahead(rng), kSteps);
      running = wait_for_lines(pid, run / "log.jsonl", static_cast<std::size_t>(target),
                               static_cast<int>(20 * full_run_ms_) + 5000);
    } else {
      // Even attempts: at a random moment of a typical run, so kills also hit start-up, the resume itself (the log
      // truncation, the checkpoint read) and the export at the end.
      std::uniform_real_distribution<double> delay_ms(0.0, full_run_ms_);
      std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(1000 * delay_ms(rng))));
    }
    const bool hit = running && psa::reliability::kill_and_reap(pid);
    landed += hit;
    mid_step += hit && count_lines(run / "log.jsonl") > static_cast<std::size_t>(newest_checkpoint_step(run));
    expect_consistent(run, attempts);
    if (HasFatalFailure()) return;
    if (fs::exists(run / "backbone.pt")) {
      // The run finished between kills: it must equal the reference, and a fresh folder gives the next kills work.
      expect_equal_to_reference(run);
      run = *tmp_ / ("killed-" + std::to_string(++rounds));
    }
  }
  EXPECT_GE(landed, kWantedKills) << attempts << " attempts";
  EXPECT_GE(mid_step, kWantedKills / 4) << "too few kills landed after uncheckpointed steps to test the log truncation";
  const auto r = psa::test::run_command(command(run, true));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_equal_to_reference(run);
  std::printf("psa-train: %d kills landed in %d runs over %d runs folders, %d after uncheckpointed steps "
              "(uninterrupted run %.0f ms)\n",
              landed, attempts, rounds + 1, mid_step, full_run_ms_);
}

}  // namespace
