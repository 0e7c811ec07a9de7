#pragma once
// Progress reporting for batch tools: a live bar when stderr is a terminal, a plain line every
// few seconds otherwise (Slurm logs, pipes), nothing at all with --quiet.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

namespace psa {

enum class ProgressMode { automatic, bar, lines, silent };

class Progress {
 public:
  // `total` is the number of work items (frames); `label` prefixes every line.
  Progress(std::string label, std::size_t total, ProgressMode mode = ProgressMode::automatic,
           double line_interval_s = 10.0);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void advance(std::size_t n = 1);  // thread-safe
  void set_status(std::string status);  // short text shown after the counters (e.g. current losses)
  void finish();                        // prints the final line once

  std::size_t done() const { return done_; }
  ProgressMode mode() const { return mode_; }
  // The text of the current status line, e.g. "cluster 12/40 30.0% 4.2 frames/s ETA 0:06"; for tests.
  std::string render() const;

 private:
  void maybe_print(bool force);
  std::string label_;
  std::size_t total_;
  ProgressMode mode_;
  double line_interval_s_;
  std::atomic<std::size_t> done_{0};
  std::chrono::steady_clock::time_point start_, last_print_;
  mutable std::mutex mutex_;
  std::string status_;
  bool finished_ = false;
};

// Default mode for tools: silent if quiet, else automatic.
ProgressMode progress_mode_for(bool quiet);

namespace detail {
// Called by the logger so log lines do not collide with a live bar.
void clear_progress_line();
}  // namespace detail

}  // namespace psa
