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

}  // namespace

RenderedFrame render_frame(const Scene& scene, const data::SensorModel& sensor, double time_s,
                           const RenderParams& params, Rng& rng) {
  if (params.tile_rings < 1 || params.tile_columns < 1)
    throw UsageError("render tiles must be at least 1 x 1, got " + std::to_string(params.tile_rings) + " x " +
                     std::to_string(params.tile_columns));
  if (!(params.reflection_rate >= 0 && params.reflection_rate <= 1) ||
      !(params.floating_rate >= 0 && params.floating_rate <= 1))
    throw UsageError("render reflection_rate and floating_rate must be in [0, 1]");
  RenderedFrame out;
  const SensorPose pose = scene.pose_at(time_s);
  out.pose = pose;
  const double ce = std::cos(pose.yaw), se = std::sin(pose.yaw);
  auto to_sensor = [&](double wx, double wy, double& sx, double& sy) {
    const double dx = wx - pose.x, dy = wy - pose.y;
    sx = ce * dx + se * dy;
    sy = -se * dx + ce * dy;
  };

  // Put every object within reach into the sensor frame.
  std::vector<PlacedPrimitive> placed;
  std::vector<Placement> object_pose(scene.objects.size());
  std::vector<bool> object_in_range(scene.objects.size(), false);
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    const double wx = o.x + o.vx * time_s, wy = o.y + o.vy * time_s;
    Placement where;
    to_sensor(wx, wy, where.x, where.y);
    where.z = scene.ground.height_at(wx, wy) + o.z_offset - pose.z;
    where.yaw = o.yaw - pose.yaw;
    object_pose[i] = where;
    double reach = 0;
    for (double a : {o.lo[0], o.hi[0]})
      for (double b : {o.lo[1], o.hi[1]}) reach = std::max(reach, std::hypot(a, b));
    if (std::hypot(where.x, where.y) - reach > sensor.max_range_m) continue;
    object_in_range[i] = true;
    for (const Primitive& part : o.parts) {
      PlacedPrimitive p = place(part, where);
      p.instance = o.instance;
      p.object = static_cast<std::uint32_t>(i);
      placed.push_back(p);
    }
  }
  TileGrid grid(sensor, params.tile_rings, params.tile_columns);
  for (std::size_t i = 0; i < placed.size(); ++i) grid.insert(placed[i], static_cast<std::uint32_t>(i));

  const int H = sensor.channels, W = sensor.columns;
  std::vector<double> cos_az(static_cast<std::size_t>(W)), sin_az(static_cast<std::size_t>(W));
  for (int c = 0; c < W; ++c) {
    const double a = sensor.azimuth_rad(c);
    cos_az[static_cast<std::size_t>(c)] = std::cos(a);
    sin_az[static_cast<std::size_t>(c)] = std::sin(a);
  }
  double lowest_occlusion = -90;
  for (const auto& o : sensor.self_occlusion) lowest_occlusion = std::max(lowest_occlusion, o.below_deg);

  const double noise = sensor.range_noise_m;
  const double det_range2 = sensor.detection_range_m * sensor.detection_range_m;
  const double exponent = sensor.intensity.incidence_exponent;
  const double origin[3] = {pose.x, pose.y, pose.z};
  out.cloud.reserve(sensor.rays());
  out.cloud.ring.reserve(sensor.rays());
  out.labels.reserve(sensor.rays());

  for (int r = 0; r < H; ++r) {
    const double el = sensor.elevation_rad(r);
    const double cel = std::cos(el), sel = std::sin(el);
    const bool may_be_occluded = sensor.elevations_deg[static_cast<std::size_t>(r)] < lowest_occlusion;
    for (int c = 0; c < W; ++c) {
      if (may_be_occluded && sensor.self_occluded(r, sensor.azimuth_rad(c))) continue;
      const double dx = cel * cos_az[static_cast<std::size_t>(c)], dy = cel * sin_az[static_cast<std::size_t>(c)];
      const double dz = sel;
      const bool floating = rng.chance(params.floating_rate);

      double best = sensor.max_range_m;
      double cos_inc = 1;
      float refl = 0;
      std::uint16_t sem = 0, inst = 0;
      bool hit = false, ground = false;
      const double dw[3] = {ce * dx - se * dy, se * dx + ce * dy, dz};
      GroundHit gh;
      if (scene.ground.intersect(origin, dw, best, gh)) {
        best = gh.t;
        cos_inc = gh.cos_incidence;
        refl = gh.reflectivity;
        sem = gh.semantic;
        hit = ground = true;
      }
      for (std::uint32_t idx : grid.at(r, c)) {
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
        cos_inc = iv.cos_incidence;
        refl = p.reflectivity;
        sem = p.semantic;
        inst = p.instance;
        hit = true;
        ground = false;
      }

      double range = best;
      if (floating) {
        // A spurious return in mid-air (dust, rain, multipath), closer than whatever the ray hit.
        range = rng.uniform(sensor.min_range_m + 0.5, std::max(sensor.min_range_m + 1.0, std::min(best, 30.0)));
        sem = semantic::outlier;
        inst = 0;
        refl = 0.05f;
        cos_inc = 1;
        hit = true;
        ground = false;
      }
      if (!hit || range < sensor.min_range_m) continue;
      // Detection: a return weaker than a 10 % target at the detection range is lost.
      const double strength = refl * std::pow(std::max(cos_inc, 0.02), exponent);
      if (!floating && range * range * 0.1 > det_range2 * strength) continue;
      if (rng.chance(sensor.dropout)) continue;
      range += rng.clipped_normal(noise, 3.0);
      if (ground && rng.chance(params.reflection_rate)) {
        // Multipath off a wet or shiny surface: the point appears behind (below) the ground.
        range += rng.uniform(0.3, 3.0);
        sem = semantic::outlier;
        inst = 0;
      }
      if (range >= sensor.max_range_m || range < sensor.min_range_m) continue;
      const double intensity = std::clamp(strength + rng.normal(0.0, sensor.intensity.noise), 0.0, 1.0);
      out.cloud.push_back(static_cast<float>(range * dx), static_cast<float>(range * dy), static_cast<float>(range * dz),
                          static_cast<float>(intensity * sensor.intensity.scale));
      out.cloud.ring.push_back(static_cast<std::uint16_t>(r));
      out.labels.push_back(data::make_label(sem, inst));
    }
  }

  // Boxes of every instance within range, with the number of points it got.
  std::vector<std::int64_t> counts(65536, 0);
  for (std::uint32_t l : out.labels) ++counts[data::instance_of(l)];
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    if (o.instance == 0 || !object_in_range[i]) continue;
    const Placement& w = object_pose[i];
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
    out.boxes.push_back(std::move(g));
  }
  return out;
}

}  // namespace psa::synth
