#pragma once
// The scene of one frame from its files, as psa-augment previews it: the points (NaN/Inf dropped and counted),
// the cluster cache's labels when given, the box cache's accepted boxes when given (boxes whose clusters have no
// finite point are skipped with a warning). psa-train reads its scenes with the stricter read_frame_scene
// (freshness and dependency checks).
#include <cstddef>
#include <string>

#include "psa/augment/scene.hpp"
#include "psa/data/frame.hpp"

namespace psa::augment {

// psa::Error naming the file when a cache is unreadable or the cluster cache's label count differs from the frame.
Scene scene_from_caches(const data::FrameRef& frame, const std::string& clusters_path, const std::string& boxes_path, std::size_t& dropped_nonfinite);

}  // namespace psa::augment
