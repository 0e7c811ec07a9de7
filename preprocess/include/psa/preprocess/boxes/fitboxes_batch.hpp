#pragma once
// psa-fitboxes' batch (docs/boxes.md): per frame, resume check, cluster cache and frame read (or the frame's
// aggregation block), box fitting and filters, the atomic box cache, and --eval matching; the run's report and
// per-class scores. The tool parses options into FitboxesOptions and calls run_fitboxes.
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "psa/data/frame.hpp"
#include "psa/preprocess/batch/batch_runner.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"
#include "psa/preprocess/boxes/temporal_aggregation.hpp"

namespace psa::preprocess {

struct FitboxesOptions {
  std::filesystem::path clusters_dir;  // psa-cluster's cache folder
  std::filesystem::path out_dir;       // box cache folder
  FrameBoxesParams params;             // fit, filters, ground (validated by run_fitboxes)
  AggregationParams aggregation;       // --aggregate; window 0 = single-frame boxes
  bool force = false;                  // recompute up-to-date frames
  bool eval = false;                   // score against GT boxes where a frame has them
  bool oracle = false;                 // write the GT boxes instead (--oracle-gt)
};

struct FitboxesResult {
  BatchReport report;
  std::map<std::string, ClassSummary> eval;  // per class (and "all") with options.eval
  std::string canonical;                     // the parameter text the caches' hash is taken of
  std::uint64_t params_hash = 0;
};

// Runs the batch over `frames` (BatchOptions from the command line; sequential_units is set for aggregation).
// psa::UsageError for invalid parameters or --aggregate with --oracle-gt; psa::Error for missing poses with
// --aggregate; failed frames are in the report.
FitboxesResult run_fitboxes(const std::vector<data::FrameRef>& frames, const FitboxesOptions& options, BatchOptions batch);

}  // namespace psa::preprocess
