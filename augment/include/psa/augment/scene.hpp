#pragma once
// The unit every augmentation acts on: the points of one frame (xyz, intensity, cluster id per point) and the
// boxes of its clusters. Operations keep the two consistent: a box moves, turns and scales exactly with the
// points of its cluster.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "psa/common/box3d.hpp"
#include "psa/common/error.hpp"
#include "psa/common/point_cloud.hpp"

namespace psa::augment {

inline constexpr std::int32_t kNoCluster = -1;  // ground, noise, or a cluster whose box was dropped

struct SceneBox {
  std::int32_t cluster = 0;  // the cluster id this box belongs to (>= 0), unique within a scene
  Box3D box;                 // sensor frame, metres / radians
};

struct Scene {
  PointCloud cloud;                   // points, sensor frame; ring/time channels are optional
  std::vector<std::int32_t> cluster;  // per point: cluster id >= 0, or kNoCluster
  std::vector<SceneBox> boxes;        // one per cluster that has a box
  ErrorContext context;               // file/frame named in errors

  std::size_t size() const { return cloud.size(); }
  bool empty() const { return cloud.empty(); }
};

// Builds a scene from a cloud, per-point labels (< 0 means "no cluster", as in the cluster cache: -2 ground,
// -1 noise) and boxes. Cluster ids without a box become kNoCluster (the reference does the same). Throws
// psa::Error (with `context`) if the label count differs from the cloud, a point is NaN/Inf, box values are not
// finite, two boxes share a cluster, or a box's cluster has no points.
Scene make_scene(PointCloud cloud, std::span<const std::int32_t> labels, std::vector<SceneBox> boxes,
                 ErrorContext context = {});

// Structural checks done at every public entry point: non-empty, sizes agree, finite points and boxes, unique
// box clusters. Boxes whose clusters have lost their points are allowed here (later steps drop them).
void check_scene(const Scene& scene, const char* operation);

// Keeps the points listed in `indices` (ascending or not), in that order, across every channel.
void keep_points(Scene& scene, std::span<const std::uint32_t> indices);

// Points per box, in the order of scene.boxes.
std::vector<std::size_t> box_point_counts(const Scene& scene);

// Cluster ids that have at least one point, ascending.
std::vector<std::int32_t> present_clusters(const Scene& scene);

}  // namespace psa::augment
