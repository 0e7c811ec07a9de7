#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>

#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/synth/frame_stats.hpp"
#include "psa/synth/object_shapes.hpp"
#include "psa/synth/ray_caster.hpp"
#include "psa/synth/scene_generator.hpp"
#include "psa/synth/semantic_ids.hpp"

using namespace psa::synth;
using psa::data::instance_of;
using psa::data::semantic_of;

namespace {

struct Rendered {
  Scene scene;
  RenderedFrame frame;
};

Rendered render(const std::string& sensor_name, std::uint64_t seed, int frame = 0, RenderParams params = {}) {
  const auto& sensor = psa::data::sensor_by_name(sensor_name);
  Rng scene_rng(seed);
  Rendered r{generate_scene({}, sensor, 5, scene_rng), {}};
  Rng rng(seed * 1000 + static_cast<std::uint64_t>(frame));
  r.frame = render_frame(r.scene, sensor, frame / sensor.frame_rate_hz, params, rng);
  return r;
}

// A flat, empty world with only what the test adds.
Scene empty_scene() {
  Scene s;
  s.ground = GroundLayout({}, {}, {}, {GroundCell{0.0, semantic::road, 0.3f}});
  s.sensor_height = 1.73;
  return s;
}

const Rendered& default_v64() {
  static const Rendered r = render("v64", 3);
  return r;
}

}  // namespace

TEST(RayCaster, EverySensorRendersItsRingsAndFieldOfView) {
  for (const auto& s : psa::data::sensor_table()) {
    const Rendered r = render(s.short_name, 11);
    const auto& c = r.frame.cloud;
    ASSERT_FALSE(c.empty()) << s.name;
    ASSERT_EQ(c.ring.size(), c.size());
    ASSERT_EQ(r.frame.labels.size(), c.size());
    std::vector<std::size_t> per_ring(static_cast<std::size_t>(s.channels), 0);
    for (std::size_t i = 0; i < c.size(); ++i) {
      const int ring = c.ring[i];
      ASSERT_LT(ring, s.channels);
      ++per_ring[static_cast<std::size_t>(ring)];
      if (semantic_of(r.frame.labels[i]) == semantic::outlier) continue;
      // Range noise moves points along their ray, so the elevation is the beam's to float precision.
      const double el = std::atan2(c.z[i], std::hypot(c.x[i], c.y[i]));
      ASSERT_NEAR(el, s.elevation_rad(ring), 2e-5) << s.name << " ring " << ring;
      const double range = std::sqrt(double(c.x[i]) * c.x[i] + double(c.y[i]) * c.y[i] + double(c.z[i]) * c.z[i]);
      ASSERT_GE(range, s.min_range_m - 1e-4);
      ASSERT_LT(range, s.max_range_m + 1e-4);
      const int col = s.column_of(std::atan2(c.y[i], c.x[i]));
      ASSERT_NEAR(std::remainder(std::atan2(c.y[i], c.x[i]) - s.azimuth_rad(col), 2 * std::numbers::pi), 0.0, 1e-4);
    }
    for (int ring = 0; ring < s.channels; ++ring)
      EXPECT_GT(per_ring[static_cast<std::size_t>(ring)], static_cast<std::size_t>(s.columns) / 5) << s.name << " ring " << ring;
    // Points come out ring by ring.
    EXPECT_TRUE(std::is_sorted(c.ring.begin(), c.ring.end())) << s.name;
    // Intensity in the sensor's own scale.
    float imax = 0;
    for (float v : c.intensity) imax = std::max(imax, v);
    EXPECT_LE(imax, s.intensity.scale);
    EXPECT_GT(imax, 0.3 * s.intensity.scale);
  }
}

TEST(RayCaster, InstancePointsLieInsideTheirBoxes) {
  const auto& sensor = psa::data::sensor_by_name("v64");
  const double tolerance = 0.01 + 3 * sensor.range_noise_m;
  for (std::uint64_t seed : {3, 4}) {
    const Rendered r = seed == 3 ? default_v64() : render("v64", seed, 2);
    std::map<std::int64_t, const psa::data::GtBox*> by_instance;
    for (const auto& b : r.frame.boxes) {
      ASSERT_TRUE(by_instance.emplace(b.instance, &b).second) << "two boxes for instance " << b.instance;
      ASSERT_GT(b.box.l, 0);
      ASSERT_GE(b.box.yaw, -std::numbers::pi);
      ASSERT_LT(b.box.yaw, std::numbers::pi);
    }
    std::map<std::int64_t, std::int64_t> counts;
    const auto& c = r.frame.cloud;
    std::size_t checked = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      const std::uint16_t id = instance_of(r.frame.labels[i]);
      if (!id) continue;
      ++counts[id];
      const auto it = by_instance.find(id);
      ASSERT_NE(it, by_instance.end()) << "instance " << id << " has points but no box";
      ASSERT_TRUE(it->second->box.contains(c.x[i], c.y[i], c.z[i], tolerance))
          << "point " << i << " of instance " << id << " (" << it->second->name << ") is outside its box";
      ++checked;
    }
    EXPECT_GT(checked, 10000u);
    for (const auto& b : r.frame.boxes) EXPECT_EQ(b.points, counts[b.instance]) << b.name << " " << b.instance;
  }
}

TEST(RayCaster, GroundClassesOnlyOnGroundSurfaces) {
  const Rendered& r = default_v64();
  const auto& sensor = psa::data::sensor_by_name("v64");
  const double noise = 3 * sensor.range_noise_m + 1e-3;
  const double step = r.scene.ground.max_step();
  const auto& p = r.frame.pose;
  const double c = std::cos(p.yaw), s = std::sin(p.yaw);
  std::size_t ground = 0, below = 0;
  for (std::size_t i = 0; i < r.frame.cloud.size(); ++i) {
    const std::uint16_t sem = semantic_of(r.frame.labels[i]);
    const double x = p.x + c * r.frame.cloud.x[i] - s * r.frame.cloud.y[i];
    const double y = p.y + s * r.frame.cloud.x[i] + c * r.frame.cloud.y[i];
    const double z = p.z + r.frame.cloud.z[i];
    const double dz = z - r.scene.ground.height_at(x, y);
    if (semantic::is_ground(sem)) {
      ++ground;
      EXPECT_EQ(instance_of(r.frame.labels[i]), 0);
      // On a cell top, or on a curb face between the tops of neighbouring cells; noise moves points along
      // their ray by up to 3 sigma, so look at the ground within that distance.
      double lo = 1e9, hi = -1e9;
      for (double ex : {-noise, 0.0, noise})
        for (double ey : {-noise, 0.0, noise}) {
          lo = std::min(lo, r.scene.ground.height_at(x + ex, y + ey));
          hi = std::max(hi, r.scene.ground.height_at(x + ex, y + ey));
        }
      ASSERT_LE(z - hi, noise) << "ground point " << i << " floats above the ground";
      ASSERT_GE(z - lo, -noise) << "ground point " << i << " is below the ground";
    } else if (sem != semantic::outlier) {
      // Nothing but reflections (outliers) lies below the ground.
      if (dz < -step - noise) ++below;
    }
  }
  EXPECT_GT(ground, 40000u);
  EXPECT_EQ(below, 0u);
}

TEST(RayCaster, KittiLikeFrameStatistics) {
  // Real KITTI (semkitti_00_00000x): 124.5k points, 54 % ground, 64 rings of 1127-2159 points.
  double ground = 0;
  const std::uint64_t seeds[] = {3, 5, 6, 7};
  for (std::uint64_t seed : seeds) {
    const Rendered r = seed == 3 ? default_v64() : render("v64", seed);
    const FrameStats st = compute_frame_stats(r.frame.cloud, &r.frame.labels);
    EXPECT_GE(st.points, 100000u) << "seed " << seed;
    EXPECT_LE(st.points, 130000u) << "seed " << seed;
    EXPECT_GE(st.ground_share, 0.35) << "seed " << seed;
    EXPECT_LE(st.ground_share, 0.75) << "seed " << seed;
    ground += st.ground_share / std::size(seeds);
    EXPECT_GE(st.clusters, 24u) << "seed " << seed;  // dozens of separable objects
    EXPECT_GE(st.instances, 24u) << "seed " << seed;
    EXPECT_EQ(st.rings, 64u);
    EXPECT_GE(st.ring_min, 800u);
    EXPECT_GE(st.ring_max, 1900u);
  }
  EXPECT_GE(ground, 0.45);
  EXPECT_LE(ground, 0.65);
}

TEST(RayCaster, OcclusionHidesWhatIsBehind) {
  Scene s = empty_scene();
  SceneObject wall;
  wall.name = "wall";
  wall.instance = 1;
  wall.label = semantic::building;
  Primitive p;
  p.half_x = 0.2;
  p.half_y = 3;
  p.half_z = 2;
  p.cz = 2;
  p.semantic = semantic::building;
  p.reflectivity = 0.5f;
  wall.parts.push_back(p);
  wall.update_bounds();
  wall.x = 10;
  SceneObject behind = wall;
  behind.instance = 2;
  behind.x = 15;
  behind.parts[0].half_y = 1;  // narrower, fully in the wall's shadow
  behind.update_bounds();
  s.objects = {wall, behind};
  Rng rng(1);
  const auto frame = render_frame(s, psa::data::sensor_by_name("v64"), 0, {}, rng);
  std::size_t on_wall = 0, on_behind = 0;
  for (std::uint32_t l : frame.labels) {
    on_wall += instance_of(l) == 1;
    on_behind += instance_of(l) == 2;
  }
  EXPECT_GT(on_wall, 500u);
  EXPECT_EQ(on_behind, 0u);
  ASSERT_EQ(frame.boxes.size(), 2u);
  EXPECT_EQ(frame.boxes[1].points, 0);
  EXPECT_NEAR(frame.boxes[0].box.cx, 10, 1e-12);
  EXPECT_NEAR(frame.boxes[0].box.cz, 2 - 1.73, 1e-12);
}

TEST(RayCaster, TileSizeNeverChangesTheOutput) {
  const auto& sensor = psa::data::sensor_by_name("v32");
  Rng scene_rng(8);
  const Scene scene = generate_scene({}, sensor, 3, scene_rng);
  RenderParams a, b;
  b.tile_rings = 1;
  b.tile_columns = 7;
  Rng ra(2), rb(2);
  const auto fa = render_frame(scene, sensor, 0.1, a, ra), fb = render_frame(scene, sensor, 0.1, b, rb);
  ASSERT_EQ(fa.cloud.size(), fb.cloud.size());
  EXPECT_EQ(fa.cloud.x, fb.cloud.x);
  EXPECT_EQ(fa.cloud.intensity, fb.cloud.intensity);
  EXPECT_EQ(fa.labels, fb.labels);
}

TEST(RayCaster, SpuriousPointsAppearOnlyAsOutliers) {
  RenderParams p;
  p.reflection_rate = 0.01;
  p.floating_rate = 0.001;
  const Rendered r = render("v64", 3, 0, p);
  std::size_t outliers = 0, below = 0;
  const auto& pose = r.frame.pose;
  for (std::size_t i = 0; i < r.frame.cloud.size(); ++i) {
    if (semantic_of(r.frame.labels[i]) != semantic::outlier) continue;
    ++outliers;
    EXPECT_EQ(instance_of(r.frame.labels[i]), 0);
    const double x = pose.x + r.frame.cloud.x[i], y = pose.y + r.frame.cloud.y[i];  // ego yaw is 0
    if (pose.z + r.frame.cloud.z[i] < r.scene.ground.height_at(x, y) - 0.1) ++below;
  }
  EXPECT_GT(outliers, 500u);
  EXPECT_GT(below, 300u);
}

TEST(RayCaster, SelfOcclusionLeavesTheKittiGaps) {
  const Rendered& r = default_v64();
  for (std::size_t i = 0; i < r.frame.cloud.size(); ++i) {
    if (r.frame.cloud.ring[i] != 63 || semantic_of(r.frame.labels[i]) == semantic::outlier) continue;
    const double az = std::atan2(r.frame.cloud.y[i], r.frame.cloud.x[i]) * 180 / std::numbers::pi;
    ASSERT_FALSE(std::abs(az) > 160 || std::abs(az) < 15) << "ring 63 point at azimuth " << az;
  }
}

TEST(RayCaster, RejectsBadRenderParameters) {
  Scene s = empty_scene();
  Rng rng(0);
  RenderParams p;
  p.tile_columns = 0;
  EXPECT_THROW(render_frame(s, psa::data::sensor_by_name("v32"), 0, p, rng), psa::UsageError);
  p = {};
  p.reflection_rate = 2;
  EXPECT_THROW(render_frame(s, psa::data::sensor_by_name("v32"), 0, p, rng), psa::UsageError);
}
