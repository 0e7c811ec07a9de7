#include "psa/augment/view_ops.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <unordered_map>

namespace psa::augment {
namespace {

struct Extent {
  float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  float size(int axis) const { return hi[axis] - lo[axis]; }
};

Extent extent_of(const PointCloud& c) {
  Extent e;
  if (c.empty()) return e;
  const std::vector<float>* axes[3] = {&c.x, &c.y, &c.z};
  for (int a = 0; a < 3; ++a) {
    const auto [mn, mx] = std::minmax_element(axes[a]->begin(), axes[a]->end());
    e.lo[a] = *mn;
    e.hi[a] = *mx;
  }
  return e;
}

// Box slot of every point (-1 when the point's cluster has no box), so per-box ops make one pass over points.
std::vector<std::int32_t> box_slot_per_point(const Scene& scene) {
  std::unordered_map<std::int32_t, std::int32_t> slot;
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) slot[scene.boxes[b].cluster] = static_cast<std::int32_t>(b);
  std::vector<std::int32_t> out(scene.size(), -1);
  for (std::size_t i = 0; i < scene.size(); ++i) {
    if (scene.cluster[i] < 0) continue;
    const auto it = slot.find(scene.cluster[i]);
    if (it != slot.end()) out[i] = it->second;
  }
  return out;
}

void rotate_xy(double angle, double& x, double& y) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double nx = c * x - s * y, ny = s * x + c * y;
  x = nx;
  y = ny;
}

}  // namespace

void random_cuboid_crop(Scene& scene, const CuboidCropParams& p, Rng& rng) {
  if (scene.size() <= p.min_points) return;  // no crop could keep more than min_points points
  const Extent e = extent_of(scene.cloud);
  const auto& c = scene.cloud;
  std::vector<std::uint32_t> kept;
  for (int attempt = 0; attempt < p.max_tries; ++attempt) {
    double fx = rng.uniform(p.min_fraction, p.max_fraction), fy = rng.uniform(p.min_fraction, p.max_fraction);
    for (int t = 1; t < p.max_tries && std::min(fx, fy) / std::max(fx, fy) < p.min_aspect; ++t) {
      fx = rng.uniform(p.min_fraction, p.max_fraction);
      fy = rng.uniform(p.min_fraction, p.max_fraction);
    }
    const std::size_t centre = rng.below(scene.size());
    const float cx = c.x[centre], cy = c.y[centre];
    const float hx = static_cast<float>(e.size(0) * fx / 2), hy = static_cast<float>(e.size(1) * fy / 2);
    kept.clear();
    std::size_t cluster_points = 0;
    for (std::size_t i = 0; i < scene.size(); ++i) {
      if (std::abs(c.x[i] - cx) <= hx && std::abs(c.y[i] - cy) <= hy) {
        kept.push_back(static_cast<std::uint32_t>(i));
        cluster_points += scene.cluster[i] >= 0;
      }
    }
    if (kept.size() > p.min_points && cluster_points >= p.min_cluster_points) {
      keep_points(scene, kept);
      return;
    }
  }
}

void world_flip(Scene& scene, double probability_x, double probability_y, Rng& rng) {
  if (rng.chance(probability_x)) {
    for (auto& y : scene.cloud.y) y = -y;
    for (auto& b : scene.boxes) {
      b.box.cy = -b.box.cy;
      b.box.yaw = -b.box.yaw;
    }
  }
  if (rng.chance(probability_y)) {
    for (auto& x : scene.cloud.x) x = -x;
    for (auto& b : scene.boxes) {
      b.box.cx = -b.box.cx;
      b.box.yaw = std::numbers::pi - b.box.yaw;
    }
  }
}

void world_rotation(Scene& scene, double max_angle_rad, Rng& rng) {
  const double angle = rng.uniform(-max_angle_rad, max_angle_rad);
  const double ca = std::cos(angle), sa = std::sin(angle);
  auto& c = scene.cloud;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double x = c.x[i], y = c.y[i];
    c.x[i] = static_cast<float>(ca * x - sa * y);
    c.y[i] = static_cast<float>(sa * x + ca * y);
  }
  for (auto& b : scene.boxes) {
    rotate_xy(angle, b.box.cx, b.box.cy);
    b.box.yaw += angle;
  }
}

void world_scaling(Scene& scene, double low, double high, Rng& rng) {
  const double s = rng.uniform(low, high);
  const float sf = static_cast<float>(s);
  for (auto* axis : {&scene.cloud.x, &scene.cloud.y, &scene.cloud.z})
    for (auto& v : *axis) v *= sf;
  for (auto& b : scene.boxes) {
    b.box.cx *= s, b.box.cy *= s, b.box.cz *= s;
    b.box.l *= s, b.box.w *= s, b.box.h *= s;
  }
}

void local_translation(Scene& scene, double max_offset_m, Rng& rng) {
  std::vector<double> dx(scene.boxes.size()), dy(scene.boxes.size());
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) {
    dx[b] = rng.uniform(-max_offset_m, max_offset_m);
    dy[b] = rng.uniform(-max_offset_m, max_offset_m);
    scene.boxes[b].box.cx += dx[b];
    scene.boxes[b].box.cy += dy[b];
  }
  const auto slot = box_slot_per_point(scene);
  for (std::size_t i = 0; i < scene.size(); ++i) {
    if (slot[i] < 0) continue;
    scene.cloud.x[i] = static_cast<float>(scene.cloud.x[i] + dx[slot[i]]);
    scene.cloud.y[i] = static_cast<float>(scene.cloud.y[i] + dy[slot[i]]);
  }
}

void local_rotation(Scene& scene, double max_angle_rad, Rng& rng) {
  std::vector<double> cos_a(scene.boxes.size()), sin_a(scene.boxes.size());
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) {
    const double angle = rng.uniform(-max_angle_rad, max_angle_rad);
    cos_a[b] = std::cos(angle);
    sin_a[b] = std::sin(angle);
    scene.boxes[b].box.yaw += angle;
  }
  const auto slot = box_slot_per_point(scene);
  for (std::size_t i = 0; i < scene.size(); ++i) {
    if (slot[i] < 0) continue;
    const auto b = static_cast<std::size_t>(slot[i]);
    const double px = scene.cloud.x[i] - scene.boxes[b].box.cx, py = scene.cloud.y[i] - scene.boxes[b].box.cy;
    scene.cloud.x[i] = static_cast<float>(scene.boxes[b].box.cx + cos_a[b] * px - sin_a[b] * py);
    scene.cloud.y[i] = static_cast<float>(scene.boxes[b].box.cy + sin_a[b] * px + cos_a[b] * py);
  }
}

void local_scaling(Scene& scene, double low, double high, Rng& rng) {
  std::vector<double> scale(scene.boxes.size());
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) {
    scale[b] = rng.uniform(low, high);
    auto& box = scene.boxes[b].box;
    box.l *= scale[b], box.w *= scale[b], box.h *= scale[b];
  }
  const auto slot = box_slot_per_point(scene);
  for (std::size_t i = 0; i < scene.size(); ++i) {
    if (slot[i] < 0) continue;
    const auto b = static_cast<std::size_t>(slot[i]);
    const auto& box = scene.boxes[b].box;
    scene.cloud.x[i] = static_cast<float>(box.cx + scale[b] * (scene.cloud.x[i] - box.cx));
    scene.cloud.y[i] = static_cast<float>(box.cy + scale[b] * (scene.cloud.y[i] - box.cy));
    scene.cloud.z[i] = static_cast<float>(box.cz + scale[b] * (scene.cloud.z[i] - box.cz));
  }
}

void drop_cuboids(Scene& scene, const DropCuboidsParams& p, Rng& rng) {
  if (scene.empty() || p.max_cuboids <= 0) return;
  const Extent e = extent_of(scene.cloud);
  std::vector<std::uint32_t> kept;
  int dropped = 0;
  do {
    if (scene.empty()) return;
    const auto& c = scene.cloud;
    const std::size_t centre = rng.below(scene.size());
    const double f = rng.uniform(p.min_fraction, p.max_fraction);
    const float cx = c.x[centre], cy = c.y[centre], cz = c.z[centre];
    const float hx = static_cast<float>(e.size(0) * f / 2), hy = static_cast<float>(e.size(1) * f / 2),
                hz = static_cast<float>(e.size(2) * f / 2);
    kept.clear();
    for (std::size_t i = 0; i < scene.size(); ++i) {
      const bool inside = std::abs(c.x[i] - cx) < hx && std::abs(c.y[i] - cy) < hy && std::abs(c.z[i] - cz) < hz;
      if (!inside) kept.push_back(static_cast<std::uint32_t>(i));
    }
    keep_points(scene, kept);
    ++dropped;
  } while (dropped < p.max_cuboids && rng.chance(p.continue_probability));
}

void wrap_headings(Scene& scene) {
  for (auto& b : scene.boxes) b.box.yaw = wrap_angle(b.box.yaw);
}

std::size_t drop_sparse_boxes(Scene& scene, std::size_t max_points) {
  const auto counts = box_point_counts(scene);
  std::unordered_map<std::int32_t, bool> drop;
  std::vector<SceneBox> kept;
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) {
    if (counts[b] <= max_points)
      drop[scene.boxes[b].cluster] = true;
    else
      kept.push_back(scene.boxes[b]);
  }
  if (drop.empty()) return 0;
  for (auto& id : scene.cluster)
    if (id >= 0 && drop.count(id)) id = kNoCluster;
  const std::size_t n = scene.boxes.size() - kept.size();
  scene.boxes.swap(kept);
  return n;
}

}  // namespace psa::augment
