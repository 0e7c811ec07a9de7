#pragma once
// The batch machinery shared by psa-cluster and psa-fitboxes: shards, worker threads, progress, per-frame
// failure isolation, and the end-of-run summary. Work is split into units (one frame, or a whole sequence
// when a stage carries state from frame to frame); units run in parallel, frames of a unit in order.
#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "psa/common/cli.hpp"
#include "psa/common/progress.hpp"
#include "psa/data/frame.hpp"

namespace psa::preprocess {

// --shard I/N: unit k belongs to shard I when hash(unit key) mod N == I. Hashing the key (not the position)
// keeps every frame in the same shard when frames are added to the dataset; the N shards cover every
// unit exactly once.
struct Shard {
  std::uint32_t index = 0;  // I, 0-based
  std::uint32_t count = 1;  // N
  // Parses "I/N" with 0 <= I < N; throws psa::UsageError otherwise.
  static Shard parse(const std::string& text);
  bool owns(const std::string& unit_key) const;
};

enum class FrameStatus { done, skipped, failed };

struct FrameOutcome {
  FrameStatus status = FrameStatus::done;
  std::string error;                     // for failed frames: the message (names file and frame)
  std::map<std::string, double> ms;      // stage timings, e.g. {"read": 2.1, "ground": 8.7}
  nlohmann::json stats = nlohmann::json::object();  // per-frame numbers for the summary (e.g. clusters)
};

struct BatchOptions {
  std::string label = "frames";     // progress-line prefix
  int jobs = 1;                     // worker threads
  Shard shard;                      // which units this process owns
  ProgressMode progress = ProgressMode::automatic;
  bool sequential_units = false;    // true: one unit per sequence (id prefix before '/'), frames in order
};

// The options every batch tool takes from its command line: --jobs, --quiet and --shard ("" = all frames).
BatchOptions batch_options_from_cli(const std::string& label, const cli::CommonOptions& common,
                                    const std::string& shard_text);

struct FrameFailure {
  std::string id;
  std::string error;
};

// What a run keeps of its frames: counts, the failures, and one number per frame and key for the summary's
// statistics. Outcomes themselves are not kept (a map and a JSON object per frame grew psa-fitboxes' RSS by
// ~3 KB per frame in the soak test, 300 MB per 100k frames); 8 bytes per frame and key remain, for the medians.
struct BatchReport {
  std::size_t frames = 0;                  // frames of this shard
  std::vector<FrameFailure> failures;      // in id order
  std::map<std::string, std::vector<double>> ms_values;    // stage timings of the done frames
  std::map<std::string, std::vector<double>> stat_values;  // numeric stats of the done and skipped frames
  std::size_t done = 0, skipped = 0, failed = 0;
  std::size_t total_in_dataset = 0; // before sharding
  double wall_s = 0;
  // Summary as JSON: counts, failed frames with errors, mean/median of every stage timing and stat.
  nlohmann::json to_json() const;
  // Human-readable summary lines (stderr).
  std::string to_text() const;
};

// `process(frame, worker)` handles one frame; `worker` in [0, jobs) lets the caller keep per-thread state.
// It may throw: the exception becomes a failed frame and the run goes on. Frames of one unit run in order on
// one worker; if a frame fails, the rest of its unit still runs.
using FrameFn = std::function<FrameOutcome(const data::FrameRef& frame, int worker)>;
BatchReport run_batch(const std::vector<data::FrameRef>& frames, const BatchOptions& options, const FrameFn& process);

// The sequence part of a frame id ("00/000123" -> "00"; ids without '/' -> "").
std::string sequence_of(const std::string& frame_id);

}  // namespace psa::preprocess
