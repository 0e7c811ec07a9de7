#include "psa/trainer/data/frame_scene.hpp"

#include <string>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/data/dataset.hpp"

namespace psa::trainer {
namespace {

template <typename T>
void gather(const std::vector<T>& from, const std::vector<std::uint32_t>& indices, std::vector<T>& to) {
  if (from.empty()) return;
  to.resize(indices.size());
  for (std::size_t i = 0; i < indices.size(); ++i) to[i] = from[indices[i]];
}

void require_file(const std::filesystem::path& path, const char* what, const char* producer, const std::string& frame) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(std::string("no ") + what + " for this frame (run " + producer + " first)", {path.string(), frame});
}

}  // namespace

FrameCachePaths frame_cache_paths(const psa::data::FrameRef& ref, const std::filesystem::path& clusters_dir,
                                  const std::filesystem::path& boxes_dir) {
  return {psa::data::cache_path(clusters_dir, ref.id, cache::extension_of(cache::CacheKind::cluster)),
          psa::data::cache_path(boxes_dir, ref.id, cache::extension_of(cache::CacheKind::box))};
}

FrameScene read_frame_scene(const psa::data::FrameRef& ref, const FrameCachePaths& caches,
                            const FrameSceneParams& params) {
  require_file(caches.clusters, "cluster cache", "psa-cluster", ref.id);
  require_file(caches.boxes, "box cache", "psa-fitboxes", ref.id);
  psa::data::Frame frame = psa::data::read_frame(ref);
  const std::size_t n = frame.cloud.size();

  cache::ClusterCache clusters;
  try {
    clusters = cache::read_cluster_cache(caches.clusters);
    cache::check_point_count(clusters.header, n, caches.clusters);
  } catch (const Error& e) {
    throw e.with_context({caches.clusters.string(), ref.id});
  }
  cache::BoxCache boxes;
  try {
    boxes = cache::read_box_cache(caches.boxes);
    cache::check_point_count(boxes.header, n, caches.boxes);
    // Boxes fitted to another clustering would pair clusters with the wrong boxes: always checked (header only).
    const auto& dependency = boxes.header.provenance.dependency_hash;
    const std::uint64_t cluster_id = cache::content_id(clusters.header);
    if (!dependency || *dependency != cluster_id)
      throw Error("stale: box cache was fitted to another cluster cache (it records " +
                      (dependency ? to_hex(*dependency) : std::string("none")) + ", " + caches.clusters.string() +
                      " is " + to_hex(cluster_id) + "); re-run psa-fitboxes",
                  {caches.boxes.string(), ref.id});
  } catch (const Error& e) {
    throw e.with_context({caches.boxes.string(), ref.id});
  }
  if (params.check_freshness) {
    const FileIdentity source = file_identity(ref.points);
    try {
      cache::verify_source(clusters.header, source, ref.points, caches.clusters);
      cache::verify_source(boxes.header, source, ref.points, caches.boxes);
    } catch (const Error& e) {
      throw e.with_context({"", ref.id});
    }
  }

  // NaN/Inf points carry no geometry; the augmentations reject them, so they leave here.
  FrameScene out;
  out.source_point.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    if (frame.cloud.is_finite(i)) out.source_point.push_back(static_cast<std::uint32_t>(i));
  PointCloud cloud;
  gather(frame.cloud.x, out.source_point, cloud.x);
  gather(frame.cloud.y, out.source_point, cloud.y);
  gather(frame.cloud.z, out.source_point, cloud.z);
  gather(frame.cloud.intensity, out.source_point, cloud.intensity);
  gather(frame.cloud.ring, out.source_point, cloud.ring);
  gather(frame.cloud.time, out.source_point, cloud.time);
  std::vector<std::int32_t> labels;
  gather(clusters.labels, out.source_point, labels);

  std::vector<char> has_points(clusters.cluster_sizes.size(), 0);
  for (const auto id : labels)
    if (id >= 0) has_points[static_cast<std::size_t>(id)] = 1;
  std::vector<augment::SceneBox> scene_boxes;
  for (const auto& record : boxes.boxes) {
    if (!record.accepted() && !params.use_rejected_clusters) continue;
    const auto id = static_cast<std::size_t>(record.cluster);
    if (id >= has_points.size() || !has_points[id]) {
      ++out.boxes_without_points;
      continue;
    }
    scene_boxes.push_back({record.cluster, record.box});
  }
  out.scene = augment::make_scene(std::move(cloud), labels, std::move(scene_boxes), {ref.points.string(), ref.id});
  return out;
}

}  // namespace psa::trainer
