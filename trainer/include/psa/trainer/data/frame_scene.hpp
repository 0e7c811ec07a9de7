#pragma once
// One frame and its preprocessing caches turned into an augmentation scene, with the checks that make a training
// run trustworthy: both caches exist, belong to this version of the frame file (size + content hash), agree on the
// point count, and the boxes were fitted to exactly this cluster cache. Shared by the pretraining dataset and any
// other loader that needs a frame with its clusters.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "psa/augment/scene.hpp"
#include "psa/data/frame.hpp"

namespace psa::trainer {

// Where the caches of one frame live: CACHE_DIR/<frame id>.clu and .box (data::cache_path).
struct FrameCachePaths {
  std::filesystem::path clusters;  // cluster cache (.clu)
  std::filesystem::path boxes;     // box cache (.box)
};

// The cache files of `ref` under the two cache folders.
FrameCachePaths frame_cache_paths(const psa::data::FrameRef& ref, const std::filesystem::path& clusters_dir,
                                  const std::filesystem::path& boxes_dir);

struct FrameSceneParams {
  bool use_rejected_clusters = false;  // clusters whose box record is rejected keep their box (default: no cluster)
  bool check_freshness = true;         // verify source identity and the box -> cluster dependency (hashes the frame)
};

struct FrameScene {
  augment::Scene scene;                 // finite points of the frame with cluster ids and boxes
  std::vector<std::uint32_t> source_point;  // per scene point: its index in the frame file (NaN/Inf points dropped)
  std::size_t boxes_without_points = 0;     // box records whose cluster has no finite point (dropped)
};

// Reads the frame, its cluster cache and its box cache. Throws psa::Error with ErrorContext{file, frame id}:
// "no cluster cache for this frame (run psa-cluster)", "stale: ...", point-count mismatches, corrupt caches, a box
// cache fitted to another cluster cache.
FrameScene read_frame_scene(const psa::data::FrameRef& ref, const FrameCachePaths& caches,
                            const FrameSceneParams& params = {});

}  // namespace psa::trainer
