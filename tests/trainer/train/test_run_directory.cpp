// The run folder: creation, refusal to overwrite a run, resume, the lock, and checkpoint rotation.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "psa/common/error.hpp"
#include "psa/trainer/train/run_directory.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::train {
namespace {

TEST(RunDirectory, CreatesTheFolderAndRefusesToOverwriteARun) {
  test::TempDir tmp;
  const fs::path root = tmp / "run";
  {
    RunDirectory run(root, {});
    EXPECT_FALSE(run.held_run());
    EXPECT_TRUE(fs::is_directory(run.checkpoint_dir()));
    EXPECT_FALSE(run.stored_config().has_value());
    run.write_config("method: sc\n");
    EXPECT_EQ(*run.stored_config(), "method: sc\n");
  }
  try {
    RunDirectory again(root, {});
    FAIL() << "an existing run was reopened without resume";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
  }
  RunDirectory resumed(root, {true, true});
  EXPECT_TRUE(resumed.held_run());
}

TEST(RunDirectory, ResumeOfAnEmptyFolderStartsIt) {
  test::TempDir tmp;
  RunDirectory run(tmp / "fresh", {true, true});
  EXPECT_FALSE(run.held_run());
  EXPECT_TRUE(run.resume_candidates().empty());
}

TEST(RunDirectory, SecondWriterFailsOnTheLock) {
  test::TempDir tmp;
  RunDirectory first(tmp / "run", {true, true});
  try {
    RunDirectory second(tmp / "run", {true, true});
    FAIL() << "two writers got the same run folder";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("lock"), std::string::npos) << e.what();
  }
  // A reader (another rank) neither locks nor writes.
  RunDirectory reader(tmp / "run", {true, false});
  reader.write_config("x: 1\n");
  EXPECT_FALSE(fs::exists(reader.config_file()));
}

TEST(RunDirectory, WriterRemovesTemporariesOfKilledWriters) {
  test::TempDir tmp;
  const fs::path root = tmp / "run";
  { RunDirectory first(root, {}); }
  // pid 999999999 is above any pid_max, so its writer is certainly gone; our own pid is alive.
  const fs::path dead_ckpt = root / "checkpoints" / "last.ckpt.psa-tmp.999999999.0";
  const fs::path dead_log = root / "log.jsonl.psa-tmp.999999999.3";
  const fs::path live = root / "checkpoints" / ("last.ckpt.psa-tmp." + std::to_string(::getpid()) + ".0");
  const fs::path unrelated = root / "notes.txt";
  for (const auto& p : {dead_ckpt, dead_log, live, unrelated}) test::write_bytes(p, "x");
  {
    RunDirectory reader(root, {true, false});  // a reader (another rank) leaves the folder alone
    EXPECT_TRUE(fs::exists(dead_ckpt));
  }
  RunDirectory resumed(root, {true, true});
  EXPECT_FALSE(fs::exists(dead_ckpt));
  EXPECT_FALSE(fs::exists(dead_log));
  EXPECT_TRUE(fs::exists(live));
  EXPECT_TRUE(fs::exists(unrelated));
}

TEST(RunDirectory, KeepsTheNewestCheckpointsAndLast) {
  test::TempDir tmp;
  RunDirectory run(tmp / "run", {});
  for (std::int64_t step : {10, 20, 30, 40}) run.write_checkpoint(step, "state " + std::to_string(step), 2);
  const auto steps = run.step_checkpoints();
  ASSERT_EQ(steps.size(), 2u);
  EXPECT_EQ(steps[0], run.step_checkpoint(40));
  EXPECT_EQ(steps[1], run.step_checkpoint(30));
  EXPECT_EQ(test::read_bytes(run.last_checkpoint()), "state 40");
  const auto candidates = run.resume_candidates();
  ASSERT_EQ(candidates.size(), 3u);
  EXPECT_EQ(candidates[0], run.last_checkpoint());
  EXPECT_EQ(candidates[1], run.step_checkpoint(40));
  // Foreign files in checkpoints/ are ignored, never deleted.
  test::write_bytes(run.checkpoint_dir() / "notes.txt", "keep me");
  run.write_checkpoint(50, "state 50", 1);
  EXPECT_EQ(run.step_checkpoints().size(), 1u);
  EXPECT_TRUE(fs::exists(run.checkpoint_dir() / "notes.txt"));
  run.write_checkpoint(60, "state 60", 0);  // 0 keeps all
  EXPECT_EQ(run.step_checkpoints().size(), 2u);
  EXPECT_EQ(run.step_checkpoint(7).filename(), "step-00000007.ckpt");
}

}  // namespace
}  // namespace psa::trainer::train
