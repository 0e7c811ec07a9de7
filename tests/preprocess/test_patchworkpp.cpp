#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "psa/common/error.hpp"
#include "psa/preprocess/ground/patchworkpp.hpp"

using psa::PointCloud;
using psa::preprocess::GroundReason;
using psa::preprocess::PatchworkPP;
using psa::preprocess::PatchworkppParams;

namespace {
// A ground plane z = -h + slope_x * x sampled on a polar grid like a spinning LiDAR, optional noise.
PointCloud polar_plane(double h, double slope_x = 0.0, double noise = 0.0, unsigned seed = 1) {
  PointCloud c;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (double r = 3.0; r < 60.0; r *= 1.03)
    for (int a = 0; a < 360; a += 2) {
      const double t = a * std::numbers::pi / 180;
      const double x = r * std::cos(t), y = r * std::sin(t);
      c.push_back(float(x), float(y), float(-h + slope_x * x + noise * n(rng)), 0.5f);
    }
  return c;
}
std::size_t count(const std::vector<GroundReason>& r, GroundReason k) {
  return static_cast<std::size_t>(std::count(r.begin(), r.end(), k));
}
}  // namespace

TEST(Patchworkpp, EmptyFrame) {
  PatchworkPP pw;
  const auto seg = pw.estimate(PointCloud{});
  EXPECT_TRUE(seg.ground.empty());
  EXPECT_TRUE(seg.nonground.empty());
  EXPECT_TRUE(seg.reason.empty());
}

TEST(Patchworkpp, OnePointIsNonGround) {
  PointCloud c;
  c.push_back(10, 0, -1.7f, 0.5f);
  PatchworkPP pw;
  const auto seg = pw.estimate(c);
  EXPECT_TRUE(seg.ground.empty());
  ASSERT_EQ(seg.nonground.size(), 1u);
  EXPECT_EQ(seg.reason[0], GroundReason::sparse_patch);
}

TEST(Patchworkpp, FlatPlaneIsAllGround) {
  const auto c = polar_plane(1.73);
  PatchworkPP pw;
  const auto seg = pw.estimate(c);
  EXPECT_EQ(seg.ground.size() + seg.nonground.size(), c.size());
  // Only sparse far patches may be lost; the plane itself must be ground.
  EXPECT_GT(double(seg.ground.size()) / c.size(), 0.97) << seg.ground.size() << " of " << c.size();
  EXPECT_EQ(count(seg.reason, GroundReason::above_plane), 0u);
}

TEST(Patchworkpp, NoisySlopeIsGround) {
  const auto c = polar_plane(1.73, 0.08, 0.02);  // 8 % grade, 2 cm noise
  PatchworkPP pw;
  const auto seg = pw.estimate(c);
  EXPECT_GT(double(seg.ground.size()) / c.size(), 0.95);
}

TEST(Patchworkpp, VerticalWallOnlyIsNonGround) {
  PointCloud c;
  for (double y = -10; y <= 10; y += 0.05)
    for (double z = -1.7; z <= 2.0; z += 0.05) c.push_back(8.0f, float(y), float(z), 0.5f);
  PatchworkPP pw;
  const auto seg = pw.estimate(c);
  // A wall has no ground: at most its bottom row may be fitted as a (thin) ground strip.
  EXPECT_LT(double(seg.ground.size()) / c.size(), 0.03) << seg.ground.size();
}

TEST(Patchworkpp, WallOnGroundSeparated) {
  auto c = polar_plane(1.73);
  const std::size_t n_ground = c.size();
  for (double y = -5; y <= 5; y += 0.05)
    for (double z = -1.5; z <= 1.5; z += 0.05) c.push_back(6.0f, float(y), float(z), 0.5f);
  PatchworkPP pw;
  const auto seg = pw.estimate(c);
  std::size_t wall_as_ground = 0;
  for (auto i : seg.ground) wall_as_ground += i >= n_ground;
  EXPECT_LT(wall_as_ground, 25u);
}

TEST(Patchworkpp, OutOfRangeAndNonFinite) {
  PointCloud c;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  c.push_back(0.5f, 0.5f, -1.7f, 0);   // inside min_range (ego vehicle)
  c.push_back(100, 0, -1.7f, 0);       // beyond max_range
  c.push_back(nan, 1, -1.7f, 0);
  c.push_back(5, inf, -1.7f, 0);
  c.push_back(5, 1, nan, 0);
  PatchworkPP pw;
  const auto seg = pw.estimate(c);
  EXPECT_TRUE(seg.ground.empty());
  EXPECT_EQ(seg.nonground.size(), 5u);
  EXPECT_EQ(seg.reason[0], GroundReason::out_of_range);
  EXPECT_EQ(seg.reason[1], GroundReason::out_of_range);
  EXPECT_EQ(seg.reason[2], GroundReason::nonfinite);
  EXPECT_EQ(seg.reason[3], GroundReason::nonfinite);
  EXPECT_EQ(seg.reason[4], GroundReason::nonfinite);
}

TEST(Patchworkpp, NanRowsDoNotDisturbTheRest) {
  auto c = polar_plane(1.73);
  PatchworkPP a;
  const auto clean = a.estimate(c);
  for (int k = 0; k < 50; ++k) c.push_back(std::numeric_limits<float>::quiet_NaN(), 0, 0, 0);
  PatchworkPP b;
  const auto dirty = b.estimate(c);
  EXPECT_EQ(clean.ground, dirty.ground);
}

TEST(Patchworkpp, ReflectedNoiseRemoved) {
  auto c = polar_plane(1.73);
  // A dark point far below the ground near the sensor, at a steep angle: a mirror reflection.
  c.push_back(4.0f, 0.2f, -4.0f, 0.05f);
  const auto idx = static_cast<std::uint32_t>(c.size() - 1);
  PatchworkPP pw;
  EXPECT_EQ(pw.estimate(c).reason[idx], GroundReason::reflected_noise);
  auto p = PatchworkppParams{};
  p.enable_rnr = false;
  PatchworkPP off(p);
  EXPECT_NE(off.estimate(c).reason[idx], GroundReason::reflected_noise);
}

TEST(Patchworkpp, DeterministicAndBufferReuse) {
  const auto c1 = polar_plane(1.73, 0.05, 0.03, 7), c2 = polar_plane(1.6, 0.0, 0.01, 9);
  PatchworkPP a, b;
  a.set_stateless(true);
  b.set_stateless(true);
  psa::preprocess::GroundSegmentation reused;
  a.estimate(c2, reused);
  a.estimate(c1, reused);  // buffers from a different frame must not leak into this one
  const auto fresh = b.estimate(c1);
  EXPECT_EQ(reused.ground, fresh.ground);
  EXPECT_EQ(reused.nonground, fresh.nonground);
}

TEST(Patchworkpp, AgleCarriesStateUnlessStateless) {
  const auto c = polar_plane(1.5, 0.0, 0.01);
  PatchworkPP pw;
  EXPECT_DOUBLE_EQ(pw.current_sensor_height(), 1.723);
  pw.estimate(c);
  // A-GLE adapts the sensor height to the observed ring-0 ground elevation.
  EXPECT_NEAR(pw.current_sensor_height(), 1.5, 0.05);
  EXPECT_NE(pw.elevation_thresholds()[0], 0.0);
  pw.reset();
  EXPECT_DOUBLE_EQ(pw.current_sensor_height(), 1.723);
  EXPECT_EQ(pw.elevation_thresholds()[0], 0.0);
  PatchworkPP st;
  st.set_stateless(true);
  st.estimate(c);
  const auto s1 = st.estimate(c);
  EXPECT_DOUBLE_EQ(s1.sensor_height_used, 1.723);
}

TEST(Patchworkpp, InvalidParameters) {
  PatchworkppParams p;
  p.num_sectors_each_zone = {16, 32};
  EXPECT_THROW(PatchworkPP{p}, psa::UsageError);
  p = {};
  p.min_range = 90;
  EXPECT_THROW(PatchworkPP{p}, psa::UsageError);
  p = {};
  p.num_iter = 0;
  EXPECT_THROW(PatchworkPP{p}, psa::UsageError);
  p = {};
  p.sensor_height = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(PatchworkPP{p}, psa::UsageError);
  try {
    p = {};
    p.num_rings_each_zone = {2, 4, 4};
    PatchworkPP{p};
    FAIL();
  } catch (const psa::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("num_rings_each_zone has 3 entries, num_zones is 4"), std::string::npos)
        << e.what();
  }
}

TEST(Patchworkpp, PresetsAndConfigBinding) {
  const auto ref = psa::preprocess::patchworkpp_preset("reference-code");
  EXPECT_EQ(ref.num_lpr, 50);
  EXPECT_DOUBLE_EQ(ref.th_seeds, 0.5);
  EXPECT_DOUBLE_EQ(ref.min_range, 0.5);
  EXPECT_EQ(psa::preprocess::patchworkpp_preset("upstream").num_lpr, 20);
  EXPECT_THROW(psa::preprocess::patchworkpp_preset("best"), psa::UsageError);
  auto p = ref;
  psa::config::Tree t;
  t.set("sensor_height", "1.84");
  t.set("num_sectors_each_zone", "[8, 16, 27, 16]");
  psa::preprocess::bind_params(p).apply(t);
  EXPECT_DOUBLE_EQ(p.sensor_height, 1.84);
  EXPECT_EQ(p.num_sectors_each_zone, (std::vector<int>{8, 16, 27, 16}));
  t.set("sensor_hieght", "1");
  EXPECT_THROW(psa::preprocess::bind_params(p).apply(t), psa::UsageError);
}

TEST(Patchworkpp, RansacRefinementOnlyWhenEnabled) {
  auto c = polar_plane(1.73);
  // Low bumps near the sensor that Patchwork++ calls non-ground but lie within 15 cm of the plane.
  PatchworkppParams p;
  p.th_dist = 0.02;  // make Patchwork++ strict so the refinement has something to recover
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-8, 8);
  for (int k = 0; k < 400; ++k) c.push_back(float(8 + u(rng) / 4), float(u(rng)), -1.73f + 0.1f, 0.5f);
  PatchworkPP off(p);
  const auto a = off.estimate(c);
  p.refine = true;
  PatchworkPP on(p);
  const auto b = on.estimate(c);
  EXPECT_GT(b.ground.size(), a.ground.size());
  PatchworkPP on2(p);
  EXPECT_EQ(on2.estimate(c).ground, b.ground);  // seeded: deterministic
}
