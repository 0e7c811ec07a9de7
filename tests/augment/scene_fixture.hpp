#pragma once
// Synthetic scenes for the augmentation tests: a ground disc (no cluster) and upright boxes at 8-25 m, each
// filled with points strictly inside it, so containment can be checked exactly after every operation.
#include <cmath>
#include <numbers>
#include <vector>

#include "psa/augment/random.hpp"
#include "psa/augment/scene.hpp"

namespace psa::augment::test {

inline Scene synthetic_scene(std::uint64_t seed, int boxes = 8, int points_per_box = 150, int ground_points = 1500) {
  Rng rng(seed);
  PointCloud cloud;
  std::vector<std::int32_t> labels;
  std::vector<SceneBox> scene_boxes;
  for (int g = 0; g < ground_points; ++g) {
    const double r = rng.uniform(3, 40), a = rng.uniform(-std::numbers::pi, std::numbers::pi);
    cloud.push_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), -1.73f, 0.2f);
    labels.push_back(-2);
  }
  for (int b = 0; b < boxes; ++b) {
    SceneBox sb;
    sb.cluster = 10 + b;
    const double r = rng.uniform(8, 25), a = 2 * std::numbers::pi * b / boxes;
    sb.box = {r * std::cos(a), r * std::sin(a), -0.9, rng.uniform(3.5, 4.5), rng.uniform(1.6, 2.0), 1.6,
              rng.uniform(-std::numbers::pi, std::numbers::pi)};
    for (int p = 0; p < points_per_box; ++p) {
      // Local coordinates inside 90 % of the box, turned by the heading.
      const double lx = rng.uniform(-0.45, 0.45) * sb.box.l, ly = rng.uniform(-0.45, 0.45) * sb.box.w;
      const double lz = rng.uniform(-0.45, 0.45) * sb.box.h;
      const double c = std::cos(sb.box.yaw), s = std::sin(sb.box.yaw);
      cloud.push_back(static_cast<float>(sb.box.cx + c * lx - s * ly), static_cast<float>(sb.box.cy + s * lx + c * ly),
                      static_cast<float>(sb.box.cz + lz), static_cast<float>(rng.uniform()));
      labels.push_back(sb.cluster);
    }
    scene_boxes.push_back(sb);
  }
  return make_scene(std::move(cloud), labels, std::move(scene_boxes), {"synthetic", "seed"});
}

// Smallest fraction, over the boxes that still have points, of a box's cluster points inside the box.
inline double worst_containment(const Scene& scene, double margin = 1e-4) {
  double worst = 1.0;
  for (const auto& b : scene.boxes) {
    std::size_t total = 0, inside = 0;
    for (std::size_t i = 0; i < scene.size(); ++i) {
      if (scene.cluster[i] != b.cluster) continue;
      ++total;
      inside += b.box.contains(scene.cloud.x[i], scene.cloud.y[i], scene.cloud.z[i], margin);
    }
    if (total > 0) worst = std::min(worst, static_cast<double>(inside) / static_cast<double>(total));
  }
  return worst;
}

inline bool same_scene(const Scene& a, const Scene& b) {
  if (a.cloud.x != b.cloud.x || a.cloud.y != b.cloud.y || a.cloud.z != b.cloud.z ||
      a.cloud.intensity != b.cloud.intensity || a.cluster != b.cluster || a.boxes.size() != b.boxes.size())
    return false;
  for (std::size_t i = 0; i < a.boxes.size(); ++i) {
    const auto &p = a.boxes[i].box, &q = b.boxes[i].box;
    if (a.boxes[i].cluster != b.boxes[i].cluster || p.cx != q.cx || p.cy != q.cy || p.cz != q.cz || p.l != q.l ||
        p.w != q.w || p.h != q.h || p.yaw != q.yaw)
      return false;
  }
  return true;
}

}  // namespace psa::augment::test
