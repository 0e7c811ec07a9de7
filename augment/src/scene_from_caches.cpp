#include "psa/augment/scene_from_caches.hpp"

#include <vector>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"

namespace psa::augment {

Scene scene_from_caches(const data::FrameRef& ref, const std::string& clusters_path, const std::string& boxes_path,
                        std::size_t& dropped_nonfinite) {
  const auto frame = data::read_frame(ref);
  const ErrorContext ctx{ref.points.string(), frame.id};
  std::vector<std::int32_t> labels(frame.cloud.size(), kNoCluster);
  std::vector<SceneBox> boxes;
  if (!clusters_path.empty()) {
    auto cache = cache::read_cluster_cache(clusters_path);
    if (cache.labels.size() != frame.cloud.size())
      throw Error("cluster cache has " + std::to_string(cache.labels.size()) + " labels, frame has " +
                      std::to_string(frame.cloud.size()) + " points",
                  {clusters_path, frame.id});
    labels = std::move(cache.labels);
  }
  if (!boxes_path.empty()) {
    for (const auto& r : cache::read_box_cache(boxes_path).boxes)
      if (r.accepted()) boxes.push_back({r.cluster, r.box});
  }
  // NaN/Inf points carry no geometry: drop them here, where the frame's indices no longer matter.
  PointCloud cloud;
  std::vector<std::int32_t> kept_labels;
  for (std::size_t i = 0; i < frame.cloud.size(); ++i) {
    if (!frame.cloud.is_finite(i)) {
      ++dropped_nonfinite;
      continue;
    }
    cloud.push_back(frame.cloud.x[i], frame.cloud.y[i], frame.cloud.z[i], frame.cloud.intensity[i]);
    kept_labels.push_back(labels[i]);
  }
  // Boxes of clusters with no (finite) points are not the scene's: drop them with a note rather than fail.
  std::vector<char> has_points;
  for (const auto id : kept_labels)
    if (id >= 0) {
      if (static_cast<std::size_t>(id) >= has_points.size()) has_points.resize(static_cast<std::size_t>(id) + 1, 0);
      has_points[static_cast<std::size_t>(id)] = 1;
    }
  std::erase_if(boxes, [&](const SceneBox& b) {
    const bool empty = static_cast<std::size_t>(b.cluster) >= has_points.size() || !has_points[static_cast<std::size_t>(b.cluster)];
    if (empty) log::warn("box of cluster " + std::to_string(b.cluster) + " has no points; skipped");
    return empty;
  });
  return make_scene(std::move(cloud), kept_labels, std::move(boxes), ctx);
}


}  // namespace psa::augment
