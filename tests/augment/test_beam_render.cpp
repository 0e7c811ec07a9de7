#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "psa/augment/beam_render.hpp"
#include "psa/augment/scan_rings.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/sensor_model.hpp"
#include "scene_fixture.hpp"
#include "test_support.hpp"

using namespace psa::augment;
using psa::data::sensor_by_name;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Points spread over the whole sphere shell 3-60 m, every one in a cluster (ids = index % 50).
Scene shell_scene(std::uint64_t seed, int n) {
  Rng rng(seed);
  psa::PointCloud cloud;
  std::vector<std::int32_t> labels;
  std::vector<SceneBox> boxes;
  for (int i = 0; i < n; ++i) {
    const double r = rng.uniform(3, 60), az = rng.uniform(-std::numbers::pi, std::numbers::pi);
    const double el = rng.uniform(-40, 25) * kDeg;
    cloud.push_back(static_cast<float>(r * std::cos(el) * std::cos(az)), static_cast<float>(r * std::cos(el) * std::sin(az)),
                    static_cast<float>(r * std::sin(el)), static_cast<float>(i % 97) / 97.0f);
    labels.push_back(i % 50);
  }
  for (int c = 0; c < 50; ++c) boxes.push_back({c, psa::Box3D{0, 0, 0, 200, 200, 200, 0}});
  return make_scene(std::move(cloud), labels, std::move(boxes));
}

// Distance in degrees from `el_deg` to the nearest beam, and the spacing around that beam.
std::pair<double, double> nearest_beam(const psa::data::SensorModel& s, double el_deg) {
  std::size_t best = 0;
  for (std::size_t r = 1; r < s.elevations_deg.size(); ++r)
    if (std::abs(s.elevations_deg[r] - el_deg) < std::abs(s.elevations_deg[best] - el_deg)) best = r;
  const auto& e = s.elevations_deg;
  const double spacing = best + 1 < e.size() ? e[best] - e[best + 1] : e[best - 1] - e[best];
  return {std::abs(e[best] - el_deg), spacing};
}

}  // namespace

TEST(BeamRender, PointsFallOnTargetRingsWithSourceAttributes) {
  const auto scene = shell_scene(1, 30000);
  for (const char* name : {"v32", "v64", "o64"}) {
    const auto& sensor = sensor_by_name(name);
    for (const double offset : {0.0, -0.2}) {
      RenderParams params;
      params.height_offset_m = offset;
      const auto r = render_beam_pattern(scene, sensor, params);
      ASSERT_GT(r.source.size(), 1000u) << name;
      ASSERT_LE(r.source.size(), sensor.rays()) << name;
      const auto out = to_scene(scene, r);
      for (std::size_t i = 0; i < out.size(); ++i) {
        const double z = out.cloud.z[i] - offset;
        const double el = std::atan2(z, std::hypot(out.cloud.x[i], out.cloud.y[i])) / kDeg;
        const auto [distance, spacing] = nearest_beam(sensor, el);
        ASSERT_LE(distance, spacing / 2 + 1e-3) << name << " point " << i << " elevation " << el;
        ASSERT_NEAR(el, sensor.elevations_deg[out.cloud.ring[i]], 1e-3);
        ASSERT_EQ(out.cluster[i], scene.cluster[r.source[i]]);
        ASSERT_EQ(out.cloud.intensity[i], scene.cloud.intensity[r.source[i]]);
        // Range is kept and within the sensor's limits.
        const auto s = r.source[i];
        const double d_out = std::sqrt(out.cloud.x[i] * out.cloud.x[i] + out.cloud.y[i] * out.cloud.y[i] + z * z);
        const double sz = scene.cloud.z[s] - offset;
        const double d_in = std::sqrt(scene.cloud.x[s] * scene.cloud.x[s] + scene.cloud.y[s] * scene.cloud.y[s] + sz * sz);
        ASSERT_NEAR(d_out, d_in, 1e-3 * d_in);
        ASSERT_GE(d_in, sensor.min_range_m);
        // The column is the one the sensor model assigns to the source point.
        // (double atan2: the float overload is too coarse next to a column edge.)
        const double az_out = std::atan2(double(out.cloud.y[i]), double(out.cloud.x[i]));
        const double az_in = std::atan2(double(scene.cloud.y[s]), double(scene.cloud.x[s]));
        ASSERT_EQ(sensor.column_of(az_out), sensor.column_of(az_in)) << "point " << s;
      }
      // Pixels are unique and ascending.
      for (std::size_t i = 1; i < r.pixel.size(); ++i) ASSERT_LT(r.pixel[i - 1], r.pixel[i]);
    }
  }
}

TEST(BeamRender, NearestPointWinsItsPixel) {
  psa::PointCloud cloud;
  cloud.push_back(20, 0, -1, 0.9f);  // far, same ray
  cloud.push_back(10, 0, -0.5f, 0.1f);
  cloud.push_back(0, 0, 0.5f, 0.5f);  // inside min range: dropped
  const auto scene = make_scene(cloud, std::vector<std::int32_t>{1, 2, -1},
                                {{1, psa::Box3D{20, 0, -1, 1, 1, 1, 0}}, {2, psa::Box3D{10, 0, -0.5, 1, 1, 1, 0}}});
  const auto r = render_beam_pattern(scene, sensor_by_name("v64"));
  ASSERT_EQ(r.source.size(), 1u);
  EXPECT_EQ(r.source[0], 1u);
  const auto out = to_scene(scene, r);
  EXPECT_EQ(out.cluster[0], 2);
  EXPECT_FLOAT_EQ(out.cloud.intensity[0], 0.1f);
}

TEST(BeamRender, NonUniformBeamTable) {
  psa::data::SensorModel s = sensor_by_name("v32");
  s.short_name = "uneven";
  s.channels = 4;
  s.elevations_deg = {5.0, 0.0, -2.0, -12.0};  // spacings 5, 2, 10 degrees
  const auto scene = shell_scene(2, 20000);
  const auto r = render_beam_pattern(scene, s);
  const auto out = to_scene(scene, r);
  ASSERT_GT(out.size(), 100u);
  std::size_t per_ring[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < out.size(); ++i) {
    const double el = std::atan2(out.cloud.z[i], std::hypot(out.cloud.x[i], out.cloud.y[i])) / kDeg;
    ASSERT_NEAR(el, s.elevations_deg[out.cloud.ring[i]], 1e-3);
    ++per_ring[out.cloud.ring[i]];
    // The source point was nearer this beam than any other.
    const auto src = r.source[i];
    const double el_in = std::atan2(scene.cloud.z[src], std::hypot(scene.cloud.x[src], scene.cloud.y[src])) / kDeg;
    for (int k = 0; k < 4; ++k) ASSERT_LE(std::abs(el_in - el) - 1e-3, std::abs(el_in - s.elevations_deg[k]));
  }
  for (const auto n : per_ring) EXPECT_GT(n, 0u);
}

TEST(BeamRender, CornerSamplingMatchesTheReferenceGrid) {
  const auto& s = sensor_by_name("v32");
  const auto scene = shell_scene(3, 20000);
  RenderParams params;
  params.sampling = PixelSampling::corner;
  const auto r = render_beam_pattern(scene, s, params);
  const auto out = to_scene(scene, r);
  ASSERT_GT(out.size(), 1000u);
  const double fov = std::abs(s.fov_up_deg) + std::abs(s.fov_down_deg);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const double el = std::atan2(out.cloud.z[i], std::hypot(out.cloud.x[i], out.cloud.y[i])) / kDeg;
    ASSERT_NEAR(el, s.fov_up_deg - out.cloud.ring[i] * fov / s.channels, 1e-3);
    // The reference's azimuth grid: pi * (1 - 2u / W) for an integer u.
    const double az = std::atan2(out.cloud.y[i], out.cloud.x[i]);
    const double u = (1.0 - az / std::numbers::pi) * s.columns / 2;
    ASSERT_NEAR(u, std::round(u), 1e-2) << "point " << i;
  }
}

TEST(BeamRender, BoxCentresSnapWithRangeKept) {
  const auto& s = sensor_by_name("v64");
  psa::PointCloud cloud;
  cloud.push_back(15, 3, -1, 0);
  const psa::Box3D box{15, 3, -1, 4, 2, 1.5, 0.3};
  const auto scene = make_scene(cloud, std::vector<std::int32_t>{0}, {{0, box}});
  const auto r = render_beam_pattern(scene, s);
  ASSERT_EQ(r.boxes.size(), 1u);
  const auto& b = r.boxes[0];
  EXPECT_NEAR(std::hypot(b.cx, b.cy, b.cz), std::hypot(box.cx, box.cy, box.cz), 1e-9);
  EXPECT_NEAR(std::atan2(b.cy, b.cx), s.azimuth_rad(s.column_of(std::atan2(box.cy, box.cx))), 1e-9);
  const int ring = s.ring_of(std::atan2(box.cz, std::hypot(box.cx, box.cy)));
  EXPECT_NEAR(std::atan2(b.cz, std::hypot(b.cx, b.cy)), s.elevation_rad(ring), 1e-9);
  EXPECT_EQ(b.l, box.l);
  EXPECT_EQ(b.yaw, box.yaw);
  // The single point and its box snap alike: the box still contains it.
  const auto out = to_scene(scene, r);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out.boxes[0].box.contains(out.cloud.x[0], out.cloud.y[0], out.cloud.z[0]));
}

// A box must move with its points. Snapping the centre on its own (reference) moves it by up to half a beam
// spacing times the range, independently of its points; following the points' mean displacement keeps the
// cluster inside its box except for the vertical spread the snapping itself adds.
TEST(BeamRender, BoxesStillContainTheirRenderedPoints) {
  const auto scene = test::synthetic_scene(11, 12, 400, 500);
  for (const char* name : {"v32", "v64", "o64"}) {
    const auto& sensor = sensor_by_name(name);
    RenderParams snap, follow;
    follow.box_centres = BoxCentreMode::follow_points;
    snap.height_offset_m = follow.height_offset_m = -0.1;
    const auto snapped = to_scene(scene, render_beam_pattern(scene, sensor, snap));
    const auto followed = to_scene(scene, render_beam_pattern(scene, sensor, follow));
    // Half the largest beam spacing at 25 m bounds how far a point moves vertically.
    double spacing = 0;
    for (std::size_t r = 1; r < sensor.elevations_deg.size(); ++r)
      spacing = std::max(spacing, sensor.elevations_deg[r - 1] - sensor.elevations_deg[r]);
    const double bound = 25.0 * std::tan(spacing / 2 * kDeg);
    RecordProperty(std::string(name) + "_snap", std::to_string(test::worst_containment(snapped)));
    RecordProperty(std::string(name) + "_follow", std::to_string(test::worst_containment(followed)));
    EXPECT_GE(test::worst_containment(followed, bound), 0.95) << name;
    EXPECT_GE(test::worst_containment(snapped, 2 * bound), 0.95) << name;
    EXPECT_GE(test::worst_containment(followed, 0.05), test::worst_containment(snapped, 0.05) - 0.02) << name;
  }
}

TEST(BeamRender, BadInputsAreClearErrors) {
  Scene empty;
  EXPECT_THROW(render_beam_pattern(empty, sensor_by_name("v32")), psa::Error);
  auto scene = shell_scene(4, 100);
  scene.cloud.z[7] = std::numeric_limits<float>::infinity();
  try {
    render_beam_pattern(scene, sensor_by_name("v32"));
    FAIL();
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("point 7"), std::string::npos) << e.what();
  }
  scene = shell_scene(4, 100);
  scene.cluster.pop_back();
  EXPECT_THROW(render_beam_pattern(scene, sensor_by_name("v32")), psa::Error);
  scene = shell_scene(4, 100);
  RenderParams bad;
  bad.height_offset_m = std::nan("");
  EXPECT_THROW(render_beam_pattern(scene, sensor_by_name("v32"), bad), psa::UsageError);
  psa::data::SensorModel no_beams;
  EXPECT_THROW(render_beam_pattern(scene, no_beams), psa::UsageError);
  EXPECT_THROW(sensor_by_name("v99"), psa::UsageError);
}

// Real frame: v64 -> v64 (same model) and -> v32. The numbers are in docs/augment.md.
TEST(BeamRender, RealKittiFrameKeepRatios) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  psa::data::FrameRef ref;
  ref.points = bin;
  ref.format = psa::data::FrameFormat::kitti;
  auto frame = psa::data::read_frame(ref);
  const std::size_t n = frame.cloud.size();
  frame.cloud.ring = rings_from_scan_order(frame.cloud);
  ASSERT_EQ(frame.cloud.ring.size(), n);
  const auto scene = make_scene(frame.cloud, std::vector<std::int32_t>(n, -1), {});
  RenderParams by_ring;
  by_ring.rows_from_source_rings = true;
  const double keep_v64_rings = double(render_beam_pattern(scene, sensor_by_name("v64"), by_ring).source.size()) / n;
  const double keep_v64 = double(render_beam_pattern(scene, sensor_by_name("v64")).source.size()) / n;
  const double keep_v32 = double(render_beam_pattern(scene, sensor_by_name("v32")).source.size()) / n;
  RecordProperty("keep_v64_rings", std::to_string(keep_v64_rings));
  RecordProperty("keep_v64", std::to_string(keep_v64));
  RecordProperty("keep_v32", std::to_string(keep_v32));
  EXPECT_GE(keep_v64_rings, 0.90);
  EXPECT_GE(keep_v64, 0.80);  // by elevation: real beams wander, so neighbouring rings merge (docs/augment.md)
  // v32's 1.33 degree beams span +10.67 .. -30.67; only about 20 of them fall inside KITTI's +2 .. -24.9, so
  // the kept ratio is about 20/64 of the rings, not 32/64.
  EXPECT_GT(keep_v32, 0.25);
  EXPECT_LT(keep_v32, 0.40);
}
