#include "psa/augment/small_object_sampling.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "psa/common/box_overlap.hpp"
#include "psa/common/error.hpp"

namespace psa::augment {

void SmallObjectParams::bind(config::Params& p, const std::string& prefix) {
  p.add(prefix + "enabled", &enabled, "paste person/cyclist-sized clusters into the scene before the views (false)");
  p.add(prefix + "max_objects", &max_objects, "objects pasted per scene at most (8)");
  p.add(prefix + "attempts", &attempts, "placements tried per object (6)");
  p.add(prefix + "max_length", &max_length, "largest box length of a database object, m (2.2)");
  p.add(prefix + "max_width", &max_width, "largest box width, m (1.2)");
  p.add(prefix + "min_height", &min_height, "smallest box height, m (0.9)");
  p.add(prefix + "max_height", &max_height, "largest box height, m (2.2)");
  p.add(prefix + "min_points", &min_points, "points a database object needs (30)");
  p.add(prefix + "max_range", &max_range, "database objects farther from their sensor are left out, m (40)");
  p.add(prefix + "range_jitter", &range_jitter, "the new range differs from the original by at most this, m (2)");
  p.add(prefix + "clearance", &clearance, "bird's-eye gap kept to every other box, m (0.3)");
  p.add(prefix + "ground_radius", &ground_radius, "scene points within this radius give the ground height, m (1.5)");
  p.add(prefix + "ground_margin", &ground_margin, "clustered points this far above the ground inside the box block it, m (0.15)");
  p.add(prefix + "max_clutter_points", &max_clutter_points, "unclustered points allowed inside the box above that (10)");
  p.add(prefix + "database_frames", &database_frames, "psa-train: training frames read into the database (200)");
}

config::Params SmallObjectParams::bind() {
  config::Params p;
  bind(p, "");
  return p;
}

void SmallObjectParams::validate() const {
  const auto positive = [](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) throw UsageError(std::string("small_object_sampling.") + name + " must be > 0, got " + std::to_string(v));
  };
  const auto non_negative = [](double v, const char* name) {
    if (!(v >= 0) || !std::isfinite(v)) throw UsageError(std::string("small_object_sampling.") + name + " must be >= 0, got " + std::to_string(v));
  };
  if (max_clutter_points < 0) throw UsageError("small_object_sampling.max_clutter_points must be >= 0, got " + std::to_string(max_clutter_points));
  if (max_objects < 0 || attempts < 1 || min_points < 1 || database_frames < 1)
    throw UsageError("small_object_sampling: max_objects must be >= 0 and attempts, min_points, database_frames >= 1 (got " +
                     std::to_string(max_objects) + ", " + std::to_string(attempts) + ", " + std::to_string(min_points) + ", " +
                     std::to_string(database_frames) + ")");
  positive(max_length, "max_length");
  positive(max_width, "max_width");
  positive(max_height, "max_height");
  positive(max_range, "max_range");
  positive(ground_radius, "ground_radius");
  non_negative(min_height, "min_height");
  non_negative(range_jitter, "range_jitter");
  non_negative(clearance, "clearance");
  non_negative(ground_margin, "ground_margin");
  if (min_height > max_height)
    throw UsageError("small_object_sampling.min_height " + std::to_string(min_height) + " exceeds max_height " + std::to_string(max_height));
}

bool is_small_object(const Box3D& b, const SmallObjectParams& p) {
  const double l = std::max(b.l, b.w), w = std::min(b.l, b.w);
  return l <= p.max_length && w <= p.max_width && b.h >= p.min_height && b.h <= p.max_height;
}

std::size_t SmallObjectDatabase::add(const Scene& scene, const SmallObjectParams& params) {
  std::size_t added = 0;
  for (const SceneBox& sb : scene.boxes) {
    if (!is_small_object(sb.box, params) || std::hypot(sb.box.cx, sb.box.cy) > params.max_range) continue;
    SmallObject o;
    o.box = sb.box;
    for (std::size_t i = 0; i < scene.size(); ++i)
      if (scene.cluster[i] == sb.cluster) {
        o.points.push_back(scene.cloud.x[i], scene.cloud.y[i], scene.cloud.z[i], scene.cloud.intensity[i]);
        if (scene.cloud.has_ring()) o.points.ring.push_back(scene.cloud.ring[i]);  // turning about z keeps the ring
      }
    if (o.points.size() < static_cast<std::size_t>(params.min_points)) continue;
    objects_.push_back(std::move(o));
    ++added;
  }
  return added;
}

namespace {

bool inside(const Box3D& b, float x, float y, float z, double bottom_margin) {
  const double c = std::cos(b.yaw), s = std::sin(b.yaw);
  const double dx = x - b.cx, dy = y - b.cy;
  const double u = c * dx + s * dy, v = -s * dx + c * dy;
  return std::abs(u) <= b.l / 2 && std::abs(v) <= b.w / 2 && z >= b.cz - b.h / 2 + bottom_margin && z <= b.cz + b.h / 2;
}

Box3D grown(Box3D b, double by) {
  b.l += 2 * by;
  b.w += 2 * by;
  return b;
}

// The ground height at (x, y): the 20th percentile of the z of the scene's unclustered points within `radius`
// (ground and small clutter; the percentile keeps clutter out); nullopt with fewer than 5 such points.
std::optional<double> ground_height(const Scene& scene, double x, double y, double radius) {
  std::vector<float> z;
  const double r2 = radius * radius;
  for (std::size_t i = 0; i < scene.size(); ++i) {
    if (scene.cluster[i] != kNoCluster) continue;
    const double dx = scene.cloud.x[i] - x, dy = scene.cloud.y[i] - y;
    if (dx * dx + dy * dy <= r2) z.push_back(scene.cloud.z[i]);
  }
  if (z.size() < 5) return std::nullopt;
  const auto k = z.size() / 5;
  std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(k), z.end());
  return z[k];
}

}  // namespace

std::size_t paste_small_objects(Scene& scene, const SmallObjectDatabase& database, const SmallObjectParams& params, Rng& rng) {
  params.validate();
  if (database.empty() || params.max_objects == 0) return 0;
  std::vector<Box3D> taken;
  for (const SceneBox& b : scene.boxes) taken.push_back(b.box);
  std::int32_t next_id = 0;
  for (const std::int32_t id : scene.cluster) next_id = std::max(next_id, id + 1);
  for (const SceneBox& b : scene.boxes) next_id = std::max(next_id, b.cluster + 1);
  std::size_t pasted = 0;
  for (int n = 0; n < params.max_objects; ++n) {
    const SmallObject& object = database.objects()[rng.below(database.size())];
    // A scene whose renderer reads rings takes objects that carry theirs.
    if (scene.cloud.has_ring() && !object.points.has_ring()) continue;
    for (int attempt = 0; attempt < params.attempts; ++attempt) {
      const double turn = rng.uniform(-M_PI, M_PI);
      const double range = std::hypot(object.box.cx, object.box.cy);
      const double new_range = std::max(1.0, range + rng.uniform(-params.range_jitter, params.range_jitter));
      const double c = std::cos(turn), s = std::sin(turn);
      // Turned about the sensor, then shifted along its new ray (a shift, not a scaling: the object keeps its size).
      const double tx = c * object.box.cx - s * object.box.cy, ty = s * object.box.cx + c * object.box.cy;
      const double shift = range > 1e-6 ? (new_range - range) / range : 0.0;
      const double dx = tx * shift, dy = ty * shift;
      Box3D box = object.box;
      box.cx = tx + dx;
      box.cy = ty + dy;
      box.yaw = object.box.yaw + turn;
      const auto ground = ground_height(scene, box.cx, box.cy, params.ground_radius);
      if (!ground) continue;
      const double lift = *ground - (object.box.cz - object.box.h / 2);
      box.cz = object.box.cz + lift;
      const Box3D guard = grown(box, params.clearance);
      if (std::any_of(taken.begin(), taken.end(), [&](const Box3D& t) { return bev_intersection_area(guard, t) > 0; })) continue;
      bool blocked = false;
      int clutter = 0;
      for (std::size_t i = 0; i < scene.size() && !blocked; ++i) {
        if (!inside(box, scene.cloud.x[i], scene.cloud.y[i], scene.cloud.z[i], params.ground_margin)) continue;
        blocked = scene.cluster[i] != kNoCluster || ++clutter > params.max_clutter_points;
      }
      if (blocked) continue;
      // Clear the box (unclustered clutter above the ground), then add the object's points, moved like its box.
      std::vector<std::uint32_t> keep;
      keep.reserve(scene.size());
      for (std::size_t i = 0; i < scene.size(); ++i)
        if (!inside(box, scene.cloud.x[i], scene.cloud.y[i], scene.cloud.z[i], params.ground_margin)) keep.push_back(static_cast<std::uint32_t>(i));
      if (keep.size() != scene.size()) keep_points(scene, keep);
      const bool ring = scene.cloud.has_ring(), time = scene.cloud.has_time();
      for (std::size_t i = 0; i < object.points.size(); ++i) {
        const double x = object.points.x[i], y = object.points.y[i];
        scene.cloud.push_back(static_cast<float>(c * x - s * y + dx), static_cast<float>(s * x + c * y + dy),
                              static_cast<float>(object.points.z[i] + lift), object.points.intensity[i]);
        if (ring) scene.cloud.ring.push_back(object.points.ring[i]);
        if (time) scene.cloud.time.push_back(0.0F);
        scene.cluster.push_back(next_id);
      }
      scene.boxes.push_back({next_id, box});
      taken.push_back(box);
      ++next_id;
      ++pasted;
      break;
    }
  }
  return pasted;
}

}  // namespace psa::augment
