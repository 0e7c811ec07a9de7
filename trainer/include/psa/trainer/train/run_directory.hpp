#pragma once
// The folder a training run owns:
//   RUN_DIR/config.yaml           the resolved configuration (every key, after presets, files and --set)
//   RUN_DIR/log.jsonl             one JSON object per logged step (jsonl_log.hpp)
//   RUN_DIR/checkpoints/step-<N>.ckpt and last.ckpt    full training state (training_state.hpp)
//   RUN_DIR/<exports>             artefacts for later stages, e.g. backbone.pt for psa-finetune
//   RUN_DIR/lock                  flock'ed by the writing process for the run's lifetime
// A new run refuses a folder that already holds one, so an earlier run is never overwritten by accident; --resume
// reopens it. Only the writer (rank 0) creates files or takes the lock; other ranks read.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace psa::trainer::train {

struct RunDirectoryOptions {
  bool resume = false;  // reopen an existing run (--resume); a folder without one is then simply started
  bool writer = true;   // this process writes files and holds the lock (rank 0 of a distributed run)
};

class RunDirectory {
 public:
  // Throws psa::UsageError when `root` already holds a run and resume is off (writer only), or when another process holds the
  // lock (naming the lock file); psa::Error when the folder cannot be created.
  RunDirectory(std::filesystem::path root, RunDirectoryOptions options);
  ~RunDirectory();
  RunDirectory(const RunDirectory&) = delete;
  RunDirectory& operator=(const RunDirectory&) = delete;

  const std::filesystem::path& root() const { return root_; }
  bool writer() const { return options_.writer; }
  // Whether the folder held a run (configuration, log or checkpoint) when it was opened.
  bool held_run() const { return held_run_; }

  std::filesystem::path config_file() const { return root_ / "config.yaml"; }
  std::filesystem::path log_file() const { return root_ / "log.jsonl"; }
  std::filesystem::path checkpoint_dir() const { return root_ / "checkpoints"; }
  std::filesystem::path last_checkpoint() const { return checkpoint_dir() / "last.ckpt"; }
  std::filesystem::path step_checkpoint(std::int64_t step) const;
  std::filesystem::path export_file(const std::string& name) const { return root_ / name; }

  // Writes config.yaml atomically (writer only; a no-op elsewhere).
  void write_config(const std::string& yaml) const;
  // The stored config.yaml, if any.
  std::optional<std::string> stored_config() const;

  // Writes `bytes` as step-<step>.ckpt and as last.ckpt (each atomically), then deletes all but the newest `keep`
  // step files (keep <= 0 keeps every one). Writer only; a no-op elsewhere.
  void write_checkpoint(std::int64_t step, const std::string& bytes, int keep) const;
  // Step checkpoints on disk, newest (highest step) first.
  std::vector<std::filesystem::path> step_checkpoints() const;
  // Candidates for a resume in order of preference: last.ckpt, then the step files newest first.
  std::vector<std::filesystem::path> resume_candidates() const;

 private:
  std::filesystem::path root_;
  RunDirectoryOptions options_;
  bool held_run_ = false;
  int lock_fd_ = -1;
};

}  // namespace psa::trainer::train
