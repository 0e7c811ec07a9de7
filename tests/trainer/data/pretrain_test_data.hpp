#pragma once
// Small pretraining datasets written on the fly: tiny hand-made frames (a ground grid plus box-shaped clusters
// with exact point counts) and caches derived from real or synthetic frames' instance labels, so the loader tests
// need neither psa-cluster nor psa-fitboxes to run.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "psa/trainer/data/pretrain_batch.hpp"
#include "psa/trainer/data/pretrain_dataset.hpp"

namespace psa::trainer::test_data {

struct TinyCluster {
  float cx = 10, cy = 0;  // centre of the cluster's 1 m cube, metres
  int points = 200;       // points drawn uniformly inside it
  bool accepted = true;   // tag of its box record
};

struct TinyFrame {
  std::string name;                   // frame id (flat folder: <name>.bin)
  std::vector<TinyCluster> clusters;  // cluster ids 0, 1, ... in this order
  int ground_points = 1500;           // ground grid points (cluster label -2)
};

// Where write_tiny_dataset put things.
struct TinyDataset {
  PretrainDataPaths paths;                // frames/, clusters/, boxes/ under the root
  std::vector<std::filesystem::path> frame_files;  // per frame, in the given order
};

// Writes <root>/frames/<name>.bin, <root>/clusters/<name>.clu and <root>/boxes/<name>.box for every frame.
TinyDataset write_tiny_dataset(const std::filesystem::path& root, const std::vector<TinyFrame>& frames,
                               std::uint64_t seed = 1);

// Writes a cluster cache whose clusters are the frame's instances (instance id > 0, any non-ground class) and a box
// cache with one axis-aligned box per cluster (accepted when it has >= 10 points), both tied to `frame_file`.
void write_caches_from_instances(const std::filesystem::path& frame_file, const std::filesystem::path& cluster_file,
                                 const std::filesystem::path& box_file);

// The caches of a frame with the given labels: boxes are axis-aligned extents, accepted unless listed in `rejected`.
void write_caches(const std::filesystem::path& frame_file, const std::vector<std::int32_t>& labels,
                  const std::filesystem::path& cluster_file, const std::filesystem::path& box_file,
                  const std::vector<std::int32_t>& rejected = {});

// A pipeline YAML file with no steps but the given ones (e.g. "[]" or "[{op: world_flip}]").
std::filesystem::path write_pipeline(const std::filesystem::path& path, const std::string& steps_flow);

// Parameters for fast, exactly predictable tests: no beam augmentation, an empty view pipeline, no voxel cap.
PretrainDataParams plain_params(const std::filesystem::path& empty_pipeline);

// The batch as bytes (every vector, in a fixed order), for byte-equality across worker counts and ranks.
std::string serialize(const PretrainBatch& batch);
// One scene of a batch as bytes (both views' voxels and their per-voxel tables), for comparing scenes across batches.
std::string serialize_scene(const PretrainBatch& batch, std::int64_t scene);

}  // namespace psa::trainer::test_data
