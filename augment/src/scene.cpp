#include "psa/augment/scene.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

namespace psa::augment {
namespace {

bool box_finite(const Box3D& b) {
  return std::isfinite(b.cx) && std::isfinite(b.cy) && std::isfinite(b.cz) && std::isfinite(b.l) &&
         std::isfinite(b.w) && std::isfinite(b.h) && std::isfinite(b.yaw);
}

template <typename T>
void keep(std::vector<T>& v, std::span<const std::uint32_t> indices) {
  if (v.empty()) return;
  std::vector<T> out(indices.size());
  for (std::size_t i = 0; i < indices.size(); ++i) out[i] = v[indices[i]];
  v.swap(out);
}

}  // namespace

void check_scene(const Scene& scene, const char* operation) {
  const auto fail = [&](const std::string& what) {
    throw Error(std::string(operation) + ": " + what, scene.context);
  };
  try {
    scene.cloud.check_consistent();
    check_per_point_size(scene.cluster.size(), scene.cloud.size(), "cluster ids");
  } catch (const Error& e) {
    throw e.with_context(scene.context);
  }
  if (scene.empty()) fail("scene has no points");
  for (std::size_t i = 0; i < scene.size(); ++i) {
    // Inline test instead of PointCloud::is_finite: this runs on every point of every view.
    const auto& c = scene.cloud;
    if (!(std::isfinite(c.x[i]) && std::isfinite(c.y[i]) && std::isfinite(c.z[i]) && std::isfinite(c.intensity[i]))) {
      std::ostringstream s;
      s << "point " << i << " is not finite (" << scene.cloud.x[i] << ", " << scene.cloud.y[i] << ", "
        << scene.cloud.z[i] << ", intensity " << scene.cloud.intensity[i] << "); drop NaN/Inf points first";
      fail(s.str());
    }
    if (scene.cluster[i] < kNoCluster)
      fail("point " + std::to_string(i) + " has cluster id " + std::to_string(scene.cluster[i]) +
           " (expected -1 or >= 0)");
  }
  std::unordered_set<std::int32_t> seen;
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) {
    const auto& box = scene.boxes[b];
    if (box.cluster < 0) fail("box " + std::to_string(b) + " has cluster id " + std::to_string(box.cluster));
    if (!box_finite(box.box)) fail("box " + std::to_string(b) + " (cluster " + std::to_string(box.cluster) +
                                   ") has a non-finite value");
    if (!seen.insert(box.cluster).second)
      fail("boxes share cluster " + std::to_string(box.cluster) + " (one box per cluster expected)");
  }
}

Scene make_scene(PointCloud cloud, std::span<const std::int32_t> labels, std::vector<SceneBox> boxes,
                 ErrorContext context) {
  try {
    check_per_point_size(labels.size(), cloud.size(), "labels");
  } catch (const Error& e) {
    throw e.with_context(context);
  }
  Scene scene;
  scene.cloud = std::move(cloud);
  scene.boxes = std::move(boxes);
  scene.context = std::move(context);
  std::unordered_set<std::int32_t> boxed;
  for (const auto& b : scene.boxes) boxed.insert(b.cluster);
  scene.cluster.resize(labels.size());
  for (std::size_t i = 0; i < labels.size(); ++i)
    scene.cluster[i] = labels[i] >= 0 && boxed.count(labels[i]) ? labels[i] : kNoCluster;
  check_scene(scene, "make_scene");
  const auto counts = box_point_counts(scene);
  for (std::size_t b = 0; b < counts.size(); ++b)
    if (counts[b] == 0)
      throw Error("make_scene: box " + std::to_string(b) + " (cluster " + std::to_string(scene.boxes[b].cluster) +
                      ") has no points in the frame",
                  scene.context);
  return scene;
}

void keep_points(Scene& scene, std::span<const std::uint32_t> indices) {
  auto& c = scene.cloud;
  keep(c.x, indices);
  keep(c.y, indices);
  keep(c.z, indices);
  keep(c.intensity, indices);
  keep(c.ring, indices);
  keep(c.time, indices);
  keep(scene.cluster, indices);
}

std::vector<std::size_t> box_point_counts(const Scene& scene) {
  std::unordered_map<std::int32_t, std::size_t> slot;
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) slot[scene.boxes[b].cluster] = b;
  std::vector<std::size_t> counts(scene.boxes.size(), 0);
  for (const auto id : scene.cluster) {
    if (id < 0) continue;
    const auto it = slot.find(id);
    if (it != slot.end()) ++counts[it->second];
  }
  return counts;
}

std::vector<std::int32_t> present_clusters(const Scene& scene) {
  std::vector<std::int32_t> ids;
  for (const auto id : scene.cluster)
    if (id >= 0) ids.push_back(id);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

}  // namespace psa::augment
