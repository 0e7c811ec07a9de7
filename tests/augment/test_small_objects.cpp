// Small-object sampling: which boxes enter the database, pasting without overlap onto the ground near the
// original range, blocked placements, determinism, and that the sampler's draws are unchanged when it is off.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "psa/augment/pipeline.hpp"
#include "psa/augment/small_object_sampling.hpp"
#include "psa/augment/two_view.hpp"
#include "psa/common/box_overlap.hpp"
#include "scene_fixture.hpp"

namespace psa::augment {
namespace {

// Ground at -1.73 m plus the fixture's cars, and three people (0.6 x 0.6 x 1.7 m) with 80 points each.
Scene scene_with_people(std::uint64_t seed) {
  Scene s = test::synthetic_scene(seed, 6, 150, 4000);
  Rng rng(seed + 99);
  for (int k = 0; k < 3; ++k) {
    const std::int32_t id = 100 + k;
    const double a = 0.5 + 2.1 * k, r = 12.0 + 3 * k;
    const Box3D box{r * std::cos(a), r * std::sin(a), -1.73 + 0.85, 0.6, 0.6, 1.7, a};
    for (int p = 0; p < 80; ++p) {
      // Within 0.28 m of the axis, so inside the 0.6 m box at any heading.
      const double rr = 0.28 * std::sqrt(rng.uniform()), aa = rng.uniform(-std::numbers::pi, std::numbers::pi);
      s.cloud.push_back(static_cast<float>(box.cx + rr * std::cos(aa)), static_cast<float>(box.cy + rr * std::sin(aa)),
                        static_cast<float>(box.cz + rng.uniform(-0.8, 0.8)), 0.4F);
      s.cluster.push_back(id);
    }
    s.boxes.push_back({id, box});
  }
  return s;
}

SmallObjectParams enabled() {
  SmallObjectParams p;
  p.enabled = true;
  return p;
}

TEST(SmallObjects, TheDatabaseTakesPersonSizedBoxesWithEnoughPoints) {
  const Scene s = scene_with_people(1);
  SmallObjectDatabase db;
  EXPECT_EQ(db.add(s, enabled()), 3u);  // the cars are too long
  for (const auto& o : db.objects()) EXPECT_EQ(o.points.size(), 80u);
  SmallObjectParams strict = enabled();
  strict.min_points = 81;
  SmallObjectDatabase none;
  EXPECT_EQ(none.add(s, strict), 0u);
  EXPECT_TRUE(is_small_object({0, 0, 0, 1.8, 0.6, 1.7, 0}, enabled()));   // a cyclist
  EXPECT_FALSE(is_small_object({0, 0, 0, 4.2, 1.8, 1.5, 0}, enabled()));  // a car
  EXPECT_FALSE(is_small_object({0, 0, 0, 0.5, 0.5, 0.5, 0}, enabled()));  // too low
}

TEST(SmallObjects, PastedObjectsOverlapNothingAndStandOnTheGround) {
  SmallObjectDatabase db;
  db.add(scene_with_people(1), enabled());
  std::size_t total = 0;
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    Scene s = scene_with_people(seed + 10);
    const std::size_t before = s.boxes.size();
    const std::size_t points_before = s.size();
    Rng rng(seed);
    const std::size_t pasted = paste_small_objects(s, db, enabled(), rng);
    total += pasted;
    ASSERT_EQ(s.boxes.size(), before + pasted);
    check_scene(s, "test");
    const auto counts = box_point_counts(s);
    for (std::size_t b = before; b < s.boxes.size(); ++b) {
      const Box3D& box = s.boxes[b].box;
      EXPECT_EQ(counts[b], 80u);                              // the object's own points, all of them
      EXPECT_NEAR(box.cz - box.h / 2, -1.73, 1e-5);           // on the ground
      const double range = std::hypot(box.cx, box.cy);
      EXPECT_TRUE(range > 10.0 - 2.0 - 1e-9 && range < 18.0 + 2.0 + 1e-9) << range;  // near one of the people's ranges
      for (std::size_t o = 0; o < s.boxes.size(); ++o) {
        if (o == b) continue;
        Box3D guard = box;
        guard.l += 2 * 0.3, guard.w += 2 * 0.3;
        EXPECT_EQ(bev_intersection_area(guard, s.boxes[o].box), 0.0) << "seed " << seed << " box " << b << " meets " << o;
      }
    }
    EXPECT_GE(s.size() + 1, points_before);  // only unclustered clutter inside a new box goes
    EXPECT_GT(test::worst_containment(s), 0.999);
  }
  EXPECT_GT(total, 40u * 4);  // most of the 8 per scene find a place
}

TEST(SmallObjects, NothingLandsInsideOtherClustersOrWalls) {
  // Every ground position is covered by a "hedge" 0.3-1.0 m above the ground, clustered (its box kept) or not (its
  // cluster rejected): no placement is free either way.
  for (const std::int32_t hedge : {500, int{kNoCluster}}) {
    Scene s = scene_with_people(2);
    Rng fill(5);
    for (int k = 0; k < 400000; ++k) {  // about 80 points per square metre, like a bush at 10 m
      const double r = fill.uniform(3, 40), a = fill.uniform(-std::numbers::pi, std::numbers::pi);
      s.cloud.push_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), static_cast<float>(fill.uniform(-1.4, -0.7)), 0.1F);
      s.cluster.push_back(hedge);
    }
    SmallObjectDatabase db;
    db.add(scene_with_people(1), enabled());
    Rng rng(1);
    EXPECT_EQ(paste_small_objects(s, db, enabled(), rng), 0u) << "hedge cluster " << hedge;
  }
}

TEST(SmallObjects, SameSeedSameViewsAndOffChangesNothing) {
  const Scene s = scene_with_people(3);
  SmallObjectDatabase db;
  db.add(scene_with_people(1), enabled());
  const ViewPipeline pipeline = ViewPipeline::reference();
  TwoViewParams on;
  on.small_objects = enabled();
  Rng a(42), b(42);
  const TwoViews x = sample_two_views(s, pipeline, on, a, &db), y = sample_two_views(s, pipeline, on, b, &db);
  EXPECT_GT(x.pasted_objects, 0u);
  EXPECT_TRUE(test::same_scene(x.query, y.query));
  EXPECT_TRUE(test::same_scene(x.key, y.key));
  // Off (or no database): the very views of a sampler that has never heard of the option.
  TwoViewParams off;
  Rng c(42), d(42), e(42);
  const TwoViews plain = sample_two_views(s, pipeline, off, c);
  const TwoViews with_db = sample_two_views(s, pipeline, off, d, &db);
  const TwoViews empty_db = sample_two_views(s, pipeline, on, e, nullptr);
  EXPECT_TRUE(test::same_scene(plain.query, with_db.query) && test::same_scene(plain.key, with_db.key));
  EXPECT_TRUE(test::same_scene(plain.query, empty_db.query) && test::same_scene(plain.key, empty_db.key));
  EXPECT_EQ(plain.pasted_objects, 0u);
}

TEST(SmallObjects, ParametersAreChecked) {
  for (const auto& bad : std::vector<void (*)(SmallObjectParams&)>{
           [](SmallObjectParams& p) { p.max_objects = -1; }, [](SmallObjectParams& p) { p.attempts = 0; },
           [](SmallObjectParams& p) { p.max_length = 0; }, [](SmallObjectParams& p) { p.min_height = 3; },
           [](SmallObjectParams& p) { p.clearance = -1; }, [](SmallObjectParams& p) { p.range_jitter = NAN; },
           [](SmallObjectParams& p) { p.max_clutter_points = -1; }}) {
    SmallObjectParams p = enabled();
    bad(p);
    EXPECT_THROW(p.validate(), UsageError);
  }
}

}  // namespace
}  // namespace psa::augment
