#include "psa/synth/ray_caster.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "psa/common/box3d.hpp"
#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/synth/semantic_ids.hpp"

namespace psa::synth {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// Primitives binned by the range-image tiles their angular bounds overlap, so a ray only tests the few
// primitives that can be in its direction. Within a tile, primitives keep their scene order, which keeps
// the random draws of porous and volumetric primitives independent of the tile size.
class TileGrid {
 public:
  TileGrid(const data::SensorModel& sensor, int tile_rings, int tile_columns)
      : rings_(sensor.channels), columns_(sensor.columns), tile_rings_(tile_rings), tile_columns_(tile_columns) {
    tile_rows_ = (rings_ + tile_rings_ - 1) / tile_rings_;
    tile_cols_ = (columns_ + tile_columns_ - 1) / tile_columns_;
    tiles_.resize(static_cast<std::size_t>(tile_rows_) * static_cast<std::size_t>(tile_cols_));
    elevations_.resize(static_cast<std::size_t>(rings_));
    for (int r = 0; r < rings_; ++r) elevations_[static_cast<std::size_t>(r)] = sensor.elevation_rad(r);
  }

  void insert(const PlacedPrimitive& p, std::uint32_t index) {
    const double d = std::hypot(p.centre_x, p.centre_y);
    const double rxy = std::hypot(p.half_x, p.half_y);
    const double z_lo = p.centre_z - p.half_z, z_hi = p.centre_z + p.half_z;
    const double r_min = std::max(0.0, d - rxy), r_max = d + rxy;
    const double e_hi = std::atan2(z_hi, z_hi > 0 ? r_min : r_max) + 1e-9;
    const double e_lo = std::atan2(z_lo, z_lo < 0 ? r_min : r_max) - 1e-9;
    // Rings are ordered by decreasing elevation.
    const auto first = std::lower_bound(elevations_.begin(), elevations_.end(), e_hi, std::greater<>());
    const auto last = std::upper_bound(elevations_.begin(), elevations_.end(), e_lo, std::greater<>());
    if (first >= last) return;
    const int ring0 = static_cast<int>(first - elevations_.begin());
    const int ring1 = static_cast<int>(last - elevations_.begin()) - 1;

    double u0, u1;  // column span, continuous, may run past W (wraps)
    if (d <= rxy + 1e-6) {
      u0 = 0;
      u1 = columns_ - 1e-9;
    } else {
      const double half = std::asin(std::min(1.0, rxy / d));
      double a0 = std::atan2(p.centre_y, p.centre_x) - half;
      if (a0 < 0) a0 += kTwoPi;
      u0 = a0 / kTwoPi * columns_;
      u1 = u0 + 2 * half / kTwoPi * columns_;
      u1 = std::min(u1, u0 + columns_ - 1e-9);
    }
    for (int tr = ring0 / tile_rings_; tr <= ring1 / tile_rings_; ++tr) {
      for (long u = static_cast<long>(std::floor(u0)); u <= static_cast<long>(std::floor(u1));) {
        const int col = static_cast<int>(((u % columns_) + columns_) % columns_);
        const int tc = col / tile_columns_;
        tiles_[static_cast<std::size_t>(tr) * static_cast<std::size_t>(tile_cols_) + static_cast<std::size_t>(tc)]
            .push_back(index);
        // Jump to the first column of the next tile (or the wrap to column 0).
        const int next_col = std::min(columns_, (tc + 1) * tile_columns_);
        u += next_col - col;
      }
    }
  }

  const std::vector<std::uint32_t>& at(int ring, int column) const {
    return tiles_[static_cast<std::size_t>(ring / tile_rings_) * static_cast<std::size_t>(tile_cols_) +
                  static_cast<std::size_t>(column / tile_columns_)];
  }

 private:
  int rings_, columns_, tile_rings_, tile_columns_, tile_rows_ = 0, tile_cols_ = 0;
  std::vector<std::vector<std::uint32_t>> tiles_;
  std::vector<double> elevations_;
};

void check_render_params(const RenderParams& params) {
  if (params.tile_rings < 1 || params.tile_columns < 1)
    throw UsageError("render tiles must be at least 1 x 1, got " + std::to_string(params.tile_rings) + " x " +
                     std::to_string(params.tile_columns));
  if (!(params.reflection_rate >= 0 && params.reflection_rate <= 1) ||
      !(params.floating_rate >= 0 && params.floating_rate <= 1))
    throw UsageError("render reflection_rate and floating_rate must be in [0, 1]");
}

// The scene's objects at one instant, in the sensor frame.
struct PlacedScene {
  std::vector<PlacedPrimitive> primitives;  // parts of the objects within reach, scene order
  std::vector<Placement> object_pose;       // every object's origin and heading in the sensor frame
  std::vector<bool> object_in_range;        // whether some part of the object can be within max range
};

PlacedScene place_objects(const Scene& scene, const data::SensorModel& sensor, const SensorPose& pose,
                          double time_s) {
  const double cos_yaw = std::cos(pose.yaw), sin_yaw = std::sin(pose.yaw);
  PlacedScene out;
  out.object_pose.resize(scene.objects.size());
  out.object_in_range.assign(scene.objects.size(), false);
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    const double wx = o.x + o.vx * time_s, wy = o.y + o.vy * time_s;
    const double dx = wx - pose.x, dy = wy - pose.y;
    Placement where;
    where.x = cos_yaw * dx + sin_yaw * dy;
    where.y = -sin_yaw * dx + cos_yaw * dy;
    where.z = scene.ground.height_at(wx, wy) + o.z_offset - pose.z;
    where.yaw = o.yaw - pose.yaw;
    out.object_pose[i] = where;
    double reach = 0;
    for (double a : {o.lo[0], o.hi[0]})
      for (double b : {o.lo[1], o.hi[1]}) reach = std::max(reach, std::hypot(a, b));
    if (std::hypot(where.x, where.y) - reach > sensor.max_range_m) continue;
    out.object_in_range[i] = true;
    for (const Primitive& part : o.parts) {
      PlacedPrimitive p = place(part, where);
      p.instance = o.instance;
      p.object = static_cast<std::uint32_t>(i);
      out.primitives.push_back(p);
    }
  }
  return out;
}

// What one ray met first.
struct RaySurface {
  double range = 0;          // distance along the ray, metres (max range when nothing was hit)
  double cos_incidence = 1;  // |cos| between the ray and the surface normal
  float reflectivity = 0;
  std::uint16_t semantic = 0, instance = 0;
  bool hit = false, ground = false;
};

// The nearest surface along a ray: the ground first, then the primitives binned in the ray's tile. Foliage and
// porous primitives draw from rng, in tile order.
RaySurface trace_ray(const Scene& scene, const std::vector<PlacedPrimitive>& placed,
                     const std::vector<std::uint32_t>& candidates, const double origin[3], const double dir_sensor[3],
                     const double dir_world[3], double max_range, Rng& rng) {
  // Locals rather than the returned struct's fields, so that they stay in registers across the intersection calls.
  double best = max_range, cos_incidence = 1;
  float reflectivity = 0;
  std::uint16_t semantic = 0, instance = 0;
  bool hit = false, ground = false;
  GroundHit gh;
  if (scene.ground.intersect(origin, dir_world, best, gh)) {
    best = gh.t;
    cos_incidence = gh.cos_incidence;
    reflectivity = gh.reflectivity;
    semantic = gh.semantic;
    hit = ground = true;
  }
  const double dx = dir_sensor[0], dy = dir_sensor[1], dz = dir_sensor[2];
  for (std::uint32_t idx : candidates) {
    const PlacedPrimitive& p = placed[idx];
    Interval iv;
    if (!intersect(p, dx, dy, dz, best, iv)) continue;
    double t = iv.t_enter;
    if (p.mean_free_path > 0) {
      // Foliage: the ray stops at an exponential depth inside the volume, or passes through it.
      t += rng.exponential(p.mean_free_path);
      if (t >= iv.t_exit || t >= best) continue;
      iv.cos_incidence = 0.7;
    } else if (p.porosity > 0 && rng.chance(p.porosity)) {
      continue;
    }
    best = t;
    cos_incidence = iv.cos_incidence;
    reflectivity = p.reflectivity;
    semantic = p.semantic;
    instance = p.instance;
    hit = true;
    ground = false;
  }
  return {best, cos_incidence, reflectivity, semantic, instance, hit, ground};
}

// The sensor's view of a traced surface: a spurious mid-air return, detection threshold, dropout, range noise,
// ground multipath and intensity noise, in that order of random draws. Appends the point unless it is lost.
void record_return(RaySurface s, bool floating, int ring, const double dir[3], const data::SensorModel& sensor,
                   const RenderParams& params, Rng& rng, RenderedFrame& out) {
  double range = s.range;
  if (floating) {
    // A spurious return in mid-air (dust, rain, multipath), closer than whatever the ray hit.
    range = rng.uniform(sensor.min_range_m + 0.5, std::max(sensor.min_range_m + 1.0, std::min(s.range, 30.0)));
    s.semantic = semantic::outlier;
    s.instance = 0;
    s.reflectivity = 0.05f;
    s.cos_incidence = 1;
    s.hit = true;
    s.ground = false;
  }
  if (!s.hit || range < sensor.min_range_m) return;
  // Detection: a return weaker than a 10 % target at the detection range is lost.
  const double strength =
      s.reflectivity * std::pow(std::max(s.cos_incidence, 0.02), sensor.intensity.incidence_exponent);
  if (!floating && range * range * 0.1 > sensor.detection_range_m * sensor.detection_range_m * strength) return;
  if (rng.chance(sensor.dropout)) return;
  range += rng.clipped_normal(sensor.range_noise_m, 3.0);
  if (s.ground && rng.chance(params.reflection_rate)) {
    // Multipath off a wet or shiny surface: the point appears behind (below) the ground.
    range += rng.uniform(0.3, 3.0);
    s.semantic = semantic::outlier;
    s.instance = 0;
  }
  if (range >= sensor.max_range_m || range < sensor.min_range_m) return;
  const double intensity = std::clamp(strength + rng.normal(0.0, sensor.intensity.noise), 0.0, 1.0);
  out.cloud.push_back(static_cast<float>(range * dir[0]), static_cast<float>(range * dir[1]),
                      static_cast<float>(range * dir[2]), static_cast<float>(intensity * sensor.intensity.scale));
  out.cloud.ring.push_back(static_cast<std::uint16_t>(ring));
  out.labels.push_back(data::make_label(s.semantic, s.instance));
}

// Every ray of the sensor, ring by ring and column by column (the order of the random draws).
void cast_rays(const Scene& scene, const data::SensorModel& sensor, const SensorPose& pose, const PlacedScene& placed,
               const RenderParams& params, Rng& rng, RenderedFrame& out) {
  TileGrid grid(sensor, params.tile_rings, params.tile_columns);
  for (std::size_t i = 0; i < placed.primitives.size(); ++i)
    grid.insert(placed.primitives[i], static_cast<std::uint32_t>(i));
  const int rings = sensor.channels, columns = sensor.columns;
  std::vector<double> cos_az(static_cast<std::size_t>(columns)), sin_az(static_cast<std::size_t>(columns));
  for (int c = 0; c < columns; ++c) {
    const double a = sensor.azimuth_rad(c);
    cos_az[static_cast<std::size_t>(c)] = std::cos(a);
    sin_az[static_cast<std::size_t>(c)] = std::sin(a);
  }
  double lowest_occlusion = -90;
  for (const auto& o : sensor.self_occlusion) lowest_occlusion = std::max(lowest_occlusion, o.below_deg);
  const double cos_yaw = std::cos(pose.yaw), sin_yaw = std::sin(pose.yaw);
  const double origin[3] = {pose.x, pose.y, pose.z};
  out.cloud.reserve(sensor.rays());
  out.cloud.ring.reserve(sensor.rays());
  out.labels.reserve(sensor.rays());
  for (int r = 0; r < rings; ++r) {
    const double el = sensor.elevation_rad(r);
    const double cos_el = std::cos(el), sin_el = std::sin(el);
    const bool may_be_occluded = sensor.elevations_deg[static_cast<std::size_t>(r)] < lowest_occlusion;
    for (int c = 0; c < columns; ++c) {
      if (may_be_occluded && sensor.self_occluded(r, sensor.azimuth_rad(c))) continue;
      const double dir[3] = {cos_el * cos_az[static_cast<std::size_t>(c)], cos_el * sin_az[static_cast<std::size_t>(c)],
                             sin_el};
      const bool floating = rng.chance(params.floating_rate);
      const double dir_world[3] = {cos_yaw * dir[0] - sin_yaw * dir[1], sin_yaw * dir[0] + cos_yaw * dir[1], dir[2]};
      const RaySurface surface =
          trace_ray(scene, placed.primitives, grid.at(r, c), origin, dir, dir_world, sensor.max_range_m, rng);
      record_return(surface, floating, r, dir, sensor, params, rng, out);
    }
  }
}

// Boxes of every instance within range, with the number of points it got.
std::vector<data::GtBox> ground_truth_boxes(const Scene& scene, const data::SensorModel& sensor,
                                            const PlacedScene& placed, const std::vector<std::uint32_t>& labels) {
  std::vector<std::int64_t> counts(65536, 0);
  for (std::uint32_t l : labels) ++counts[data::instance_of(l)];
  std::vector<data::GtBox> boxes;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    if (o.instance == 0 || !placed.object_in_range[i]) continue;
    const Placement& w = placed.object_pose[i];
    if (std::hypot(w.x, w.y) > sensor.max_range_m) continue;
    const double lx = (o.lo[0] + o.hi[0]) / 2, ly = (o.lo[1] + o.hi[1]) / 2;
    const double cw = std::cos(w.yaw), sw = std::sin(w.yaw);
    data::GtBox g;
    g.box.cx = w.x + cw * lx - sw * ly;
    g.box.cy = w.y + sw * lx + cw * ly;
    g.box.cz = w.z + (o.lo[2] + o.hi[2]) / 2;
    g.box.l = o.hi[0] - o.lo[0];
    g.box.w = o.hi[1] - o.lo[1];
    g.box.h = o.hi[2] - o.lo[2];
    g.box.yaw = wrap_angle(w.yaw);
    g.label = o.label;
    g.instance = o.instance;
    g.points = counts[o.instance];
    g.name = o.name;
    boxes.push_back(std::move(g));
  }
  return boxes;
}

}  // namespace

RenderedFrame render_frame(const Scene& scene, const data::SensorModel& sensor, double time_s,
                           const RenderParams& params, Rng& rng) {
  check_render_params(params);
  RenderedFrame out;
  out.pose = scene.pose_at(time_s);
  const PlacedScene placed = place_objects(scene, sensor, out.pose, time_s);
  cast_rays(scene, sensor, out.pose, placed, params, rng, out);
  out.boxes = ground_truth_boxes(scene, sensor, placed, out.labels);
  return out;
}

}  // namespace psa::synth
