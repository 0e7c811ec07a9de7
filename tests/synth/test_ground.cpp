#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "psa/common/error.hpp"
#include "psa/synth/ground.hpp"
#include "psa/synth/random.hpp"
#include "psa/synth/semantic_ids.hpp"

using namespace psa::synth;

namespace {
// Road for y < 3, a 0.15 m sidewalk for y >= 3; one x break at 20 where the sidewalk turns into terrain.
GroundLayout street(GroundSurface base = {}) {
  std::vector<GroundCell> cells = {{0.0, semantic::road, 0.2f}, {0.15, semantic::sidewalk, 0.3f},
                                   {0.0, semantic::road, 0.2f}, {0.2, semantic::terrain, 0.3f}};
  return GroundLayout(base, {20.0}, {3.0}, cells, {{0.0, 0.075, 0.0, 0.0}});
}
bool cast(const GroundLayout& g, double ox, double oy, double oz, double dx, double dy, double dz, GroundHit& h) {
  const double n = std::sqrt(dx * dx + dy * dy + dz * dz);
  const double o[3] = {ox, oy, oz}, d[3] = {dx / n, dy / n, dz / n};
  return g.intersect(o, d, 200.0, h);
}
}  // namespace

TEST(Ground, FlatRoadAt45Degrees) {
  GroundHit h;
  ASSERT_TRUE(cast(street(), 0, -1, 1.73, 1, 0, -1, h));
  EXPECT_NEAR(h.t, 1.73 * std::sqrt(2.0), 1e-9);
  EXPECT_EQ(h.semantic, semantic::road);
  EXPECT_NEAR(h.cos_incidence, std::sqrt(0.5), 1e-9);
  EXPECT_FALSE(cast(street(), 0, -1, 1.73, 1, 0, 0.1, h));  // looking up
}

TEST(Ground, CurbFaceBelongsToTheSidewalk) {
  GroundHit h;
  // A ray skimming 5 cm above the road towards +y meets the 15 cm curb face at y = 3.
  ASSERT_TRUE(cast(street(), 0, 0, 0.05, 0, 1, 0, h));
  EXPECT_NEAR(h.t, 3.0, 1e-9);
  EXPECT_EQ(h.semantic, semantic::sidewalk);
  // 20 cm up it clears the curb and lands on nothing (flat sidewalk never rises).
  EXPECT_FALSE(cast(street(), 0, 0, 0.2, 0, 1, 0, h));
  // Descending onto the sidewalk top.
  ASSERT_TRUE(cast(street(), 0, 0, 1.15, 0, 1, -0.2, h));
  EXPECT_NEAR(h.t * 0.2 / std::sqrt(1.04), 1.0, 1e-9);
  EXPECT_EQ(h.semantic, semantic::sidewalk);
  // Across the x break the raised cell is terrain, and its face is terrain too.
  ASSERT_TRUE(cast(street(), 25, 0, 0.1, 0, 1, 0, h));
  EXPECT_EQ(h.semantic, semantic::terrain);
}

TEST(Ground, LaneMarkingsOnlyOnRoad) {
  const GroundLayout g = street();
  EXPECT_EQ(g.semantic_at(5, 0.05), semantic::lane_marking);
  EXPECT_EQ(g.semantic_at(5, 0.2), semantic::road);
  EXPECT_EQ(g.semantic_at(5, 4), semantic::sidewalk);
  GroundHit h;
  ASSERT_TRUE(cast(g, 0, 0, 1.73, 1, 0, -0.3, h));
  EXPECT_EQ(h.semantic, semantic::lane_marking);
  EXPECT_NEAR(g.max_step(), 0.2, 1e-12);
}

TEST(Ground, HitsLieOnTheCurvedSurface) {
  GroundSurface base{0.1, 0.03, -0.01, 8e-5, -4e-4};
  const GroundLayout g = street(base);
  Rng rng(9);
  int hits = 0;
  for (int i = 0; i < 5000; ++i) {
    const double ox = rng.uniform(-10, 40), oy = rng.uniform(-5, 8);
    const double oz = g.height_at(ox, oy) + 1.73;
    const double a = rng.uniform(-3.14, 3.14), e = rng.uniform(-0.6, 0.05);
    GroundHit h;
    const double d[3] = {std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)};
    const double o[3] = {ox, oy, oz};
    if (!g.intersect(o, d, 150.0, h)) continue;
    ++hits;
    const double x = ox + h.t * d[0], y = oy + h.t * d[1], z = oz + h.t * d[2];
    // On a cell top (height_at) or on a curb face between the cell tops (within the step).
    // At a face the hit lies on the break line, where height_at may pick either neighbour.
    const double eps = 1e-6;
    const double top = std::max({g.height_at(x - eps, y - eps), g.height_at(x + eps, y - eps), g.height_at(x - eps, y + eps),
                                 g.height_at(x + eps, y + eps)});
    const double dz = z - top;
    ASSERT_LE(dz, 1e-7);
    ASSERT_GE(dz, -0.2 - 1e-7);
    if (dz < -1e-5) {
      ASSERT_TRUE(std::abs(y - 3.0) < 1e-6 || std::abs(x - 20.0) < 1e-6) << "below a cell top away from a face";
    }
    ASSERT_TRUE(semantic::is_ground(h.semantic));
  }
  EXPECT_GT(hits, 3000);
}

TEST(Ground, RejectsInconsistentLayouts) {
  EXPECT_THROW(GroundLayout({}, {1.0}, {}, {GroundCell{}}), psa::Error);
  EXPECT_THROW(GroundLayout({}, {2.0, 1.0}, {}, std::vector<GroundCell>(3)), psa::Error);
  EXPECT_NO_THROW(GroundLayout({}, {1.0, 2.0}, {}, std::vector<GroundCell>(3)));
}
