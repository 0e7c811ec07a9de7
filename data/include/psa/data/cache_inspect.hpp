#pragma once
// psa-inspect's two jobs as library calls (docs/formats.md): describing per-frame caches (text or JSON, optionally
// checked against their source frame, cluster labels exported as .i32), and verifying that every frame of a
// dataset has a present, intact and fresh cache. Both print their report (stdout) and errors (stderr) as the tool
// does and return its exit status.
#include <string>
#include <vector>

namespace psa::data {

struct InspectOptions {
  std::vector<std::string> caches;  // cache files to inspect
  bool json_output = false;         // JSON instead of text
  bool list = false;                // text: one line per box / cluster
  std::string frame;                // source frame to verify every cache against; empty = no check
  std::string labels_i32;           // cluster cache only: write its labels here ("-" = stdout); empty = no export
};

// Describes every cache of `options.caches`; 0 when all read (and match the frame), 1 otherwise. psa::UsageError
// for contradictory options (--labels-i32 with several caches, or to stdout together with --json).
int inspect_caches(const InspectOptions& options);

struct VerifyOptions {
  std::string dataset;                // dataset folder / frame list whose frames must have caches
  std::string format = "auto";        // frame format for discovery (as psa-cluster --format)
  std::string clusters_dir;           // cluster caches, CACHE_DIR/<id>.clu; empty = not checked
  std::string boxes_dir;              // box caches, CACHE_DIR/<id>.box; empty = not checked
  std::string cluster_params_hash;    // expected params hash (hex, from the psa-cluster --summary); empty = consensus
  std::string box_params_hash;        // expected params hash of the box caches; empty = consensus
  std::string missing_list;           // write the ids of frames needing a re-run here (psa-cluster --frames)
  bool json_output = false;           // JSON report on stdout instead of text
};

// Checks every frame of options.dataset against its caches; 0 when all are present, intact and fresh.
int verify_dataset_caches(const VerifyOptions& options);

}  // namespace psa::data
