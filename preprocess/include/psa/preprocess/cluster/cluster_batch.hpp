#pragma once
// psa-cluster's batch (docs/clustering.md): per frame, the resume check, the stateful-ground replay of up-to-date
// frames, ground segmentation + HDBSCAN, the atomic cluster cache, and --eval scores. The tool parses options into
// ClusterBatchOptions and calls run_cluster_batch.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "psa/data/frame.hpp"
#include "psa/preprocess/batch/batch_runner.hpp"
#include "psa/preprocess/cluster/cluster_pipeline.hpp"

namespace psa::preprocess {

struct ClusterBatchOptions {
  std::filesystem::path out_dir;  // cluster cache folder
  ClusterPipelineParams params;   // ground, clustering, input conditioning (validated by run_cluster_batch)
  bool force = false;             // recompute up-to-date frames
  bool eval = false;              // ground F1 and instance ARI where a frame has labels
};

struct ClusterBatchResult {
  BatchReport report;
  std::string canonical;  // the parameter text the caches' hash is taken of
  std::uint64_t params_hash = 0;
};

// Runs the batch over `frames`; with stateful ground (params.stateless_ground false) one unit per sequence.
ClusterBatchResult run_cluster_batch(const std::vector<data::FrameRef>& frames, const ClusterBatchOptions& options, BatchOptions batch);

}  // namespace psa::preprocess
