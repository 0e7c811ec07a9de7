#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "psa/synth/primitives.hpp"
#include "psa/synth/random.hpp"

using namespace psa::synth;

namespace {
Primitive make(Shape s, double cx, double cy, double cz, double hx, double hy, double hz, double yaw = 0) {
  Primitive p;
  p.shape = s;
  p.cx = cx;
  p.cy = cy;
  p.cz = cz;
  p.half_x = hx;
  p.half_y = hy;
  p.half_z = hz;
  p.yaw = yaw;
  return p;
}
bool hit(const Primitive& p, Placement w, double dx, double dy, double dz, Interval& iv, double t_max = 1e9) {
  const double n = std::sqrt(dx * dx + dy * dy + dz * dz);
  return intersect(place(p, w), dx / n, dy / n, dz / n, t_max, iv);
}
}  // namespace

TEST(Primitives, BoxFaceOnHit) {
  Interval iv;
  ASSERT_TRUE(hit(make(Shape::box, 10, 0, 0, 1, 2, 1), {}, 1, 0, 0, iv));
  EXPECT_NEAR(iv.t_enter, 9.0, 1e-12);
  EXPECT_NEAR(iv.t_exit, 11.0, 1e-12);
  EXPECT_NEAR(iv.cos_incidence, 1.0, 1e-12);
  EXPECT_FALSE(hit(make(Shape::box, 10, 0, 0, 1, 2, 1), {}, 0, 1, 0, iv));      // looking away
  EXPECT_FALSE(hit(make(Shape::box, 10, 0, 0, 1, 2, 1), {}, 1, 0, 0, iv, 8.9));  // beyond t_max
  EXPECT_FALSE(hit(make(Shape::box, 0, 0, 0, 1, 1, 1), {}, 1, 0, 0, iv));        // sensor inside
}

TEST(Primitives, PlacementRotatesAndTranslates) {
  // A 4 m x 1 m box, turned by 90 degrees and placed 10 m ahead, is 1 m deep along the ray.
  Interval iv;
  Placement w{10, 0, 0, std::numbers::pi / 2};
  ASSERT_TRUE(hit(make(Shape::box, 0, 0, 0, 2, 0.5, 1), w, 1, 0, 0, iv));
  EXPECT_NEAR(iv.t_enter, 9.5, 1e-9);
  // The part's own offset is rotated with the object: local +x becomes world +y.
  ASSERT_TRUE(hit(make(Shape::box, 3, 0, 0, 0.5, 0.5, 0.5), w, 10, 3, 0, iv));
  double lo[3], hi[3];
  local_bounds(make(Shape::box, 0, 0, 0, 2, 0.5, 1, std::numbers::pi / 2), lo, hi);
  EXPECT_NEAR(hi[0], 0.5, 1e-12);
  EXPECT_NEAR(hi[1], 2.0, 1e-12);
}

TEST(Primitives, CylinderSideAndCap) {
  Interval iv;
  ASSERT_TRUE(hit(make(Shape::cylinder, 5, 0, 0, 0.5, 0.5, 2), {}, 1, 0, 0, iv));
  EXPECT_NEAR(iv.t_enter, 4.5, 1e-12);
  EXPECT_NEAR(iv.cos_incidence, 1.0, 1e-12);
  // Straight down onto the top cap of a cylinder standing below the sensor.
  ASSERT_TRUE(hit(make(Shape::cylinder, 0, 0, -3, 1, 1, 1), {}, 0, 0, -1, iv));
  EXPECT_NEAR(iv.t_enter, 2.0, 1e-12);
  EXPECT_NEAR(iv.cos_incidence, 1.0, 1e-12);
  EXPECT_FALSE(hit(make(Shape::cylinder, 5, 0, 0, 0.5, 0.5, 2), {}, 1, 0.2, 0, iv));  // passes beside it
  EXPECT_FALSE(hit(make(Shape::cylinder, 5, 0, 0, 0.5, 0.5, 2), {}, 1, 0, 1, iv));    // passes over it
}

TEST(Primitives, EllipsoidMatchesTheSphereFormula) {
  Interval iv;
  ASSERT_TRUE(hit(make(Shape::ellipsoid, 10, 0, 0, 1, 1, 1), {}, 1, 0, 0, iv));
  EXPECT_NEAR(iv.t_enter, 9.0, 1e-12);
  EXPECT_NEAR(iv.t_exit, 11.0, 1e-12);
  // A flattened ellipsoid: the ray from above meets its top at half_z.
  ASSERT_TRUE(hit(make(Shape::ellipsoid, 0, 0, -5, 3, 3, 0.5), {}, 0, 0, -1, iv));
  EXPECT_NEAR(iv.t_enter, 4.5, 1e-12);
  EXPECT_FALSE(hit(make(Shape::ellipsoid, 10, 0, 0, 1, 1, 1), {}, 1, 0.2, 0, iv));
}

TEST(Primitives, HitPointsLieOnTheSurface) {
  // Property check: for random shapes and rays, the entry point is on the boundary of the shape.
  Rng rng(5);
  int hits = 0;
  for (int i = 0; i < 3000; ++i) {
    const Shape s = static_cast<Shape>(i % 3);
    const Primitive p = make(s, rng.uniform(2, 8), rng.uniform(-3, 3), rng.uniform(-2, 1), rng.uniform(0.2, 2),
                             rng.uniform(0.2, 2), rng.uniform(0.2, 2), rng.uniform(-3, 3));
    const Placement w{rng.uniform(-1, 1), rng.uniform(-1, 1), 0, rng.uniform(-3, 3)};
    const PlacedPrimitive q = place(p, w);
    const double dx = rng.normal(), dy = rng.normal(), dz = rng.normal() * 0.3;
    const double n = std::sqrt(dx * dx + dy * dy + dz * dz);
    Interval iv;
    if (!intersect(q, dx / n, dy / n, dz / n, 1e9, iv)) continue;
    ++hits;
    // Into the primitive frame.
    const double px = dx / n * iv.t_enter - q.centre_x, py = dy / n * iv.t_enter - q.centre_y, pz = dz / n * iv.t_enter - q.centre_z;
    const double lx = q.cos_yaw * px + q.sin_yaw * py, ly = -q.sin_yaw * px + q.cos_yaw * py;
    double f;  // 0 on the surface
    if (s == Shape::box)
      f = std::max({std::abs(lx) / q.half_x, std::abs(ly) / q.half_y, std::abs(pz) / q.half_z}) - 1;
    else if (s == Shape::ellipsoid)
      f = std::sqrt(lx * lx / (q.half_x * q.half_x) + ly * ly / (q.half_y * q.half_y) + pz * pz / (q.half_z * q.half_z)) - 1;
    else
      f = std::max(std::hypot(lx, ly) / q.half_x, std::abs(pz) / q.half_z) - 1;
    ASSERT_NEAR(f, 0.0, 1e-9) << "shape " << i % 3;
    ASSERT_GE(iv.t_exit, iv.t_enter);
  }
  EXPECT_GT(hits, 100);
}
