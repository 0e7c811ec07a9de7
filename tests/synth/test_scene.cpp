#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "psa/common/error.hpp"
#include "psa/synth/object_shapes.hpp"
#include "psa/synth/scene_generator.hpp"
#include "psa/synth/semantic_ids.hpp"

using namespace psa::synth;

namespace {
Scene scene_for(std::uint64_t seed, int frames = 10) {
  Rng rng(seed);
  return generate_scene({}, psa::data::sensor_by_name("v64"), frames, rng);
}
}  // namespace

TEST(Scene, SameSeedSameSceneOtherSeedOtherScene) {
  const Scene a = scene_for(1), b = scene_for(1), c = scene_for(2);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    EXPECT_EQ(a.objects[i].x, b.objects[i].x);
    EXPECT_EQ(a.objects[i].parts.size(), b.objects[i].parts.size());
  }
  EXPECT_TRUE(a.objects.size() != c.objects.size() || a.objects[0].x != c.objects[0].x);
}

TEST(Scene, HasEveryKindOfObjectWithUniqueInstances) {
  std::multiset<std::string> names;
  std::set<std::uint16_t> instances;
  std::size_t things = 0, moving = 0;
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    const Scene s = scene_for(seed);
    std::set<std::uint16_t> ids;
    for (const auto& o : s.objects) {
      names.insert(o.name);
      if (o.instance) {
        EXPECT_TRUE(ids.insert(o.instance).second) << "instance " << o.instance << " used twice";
        ++things;
      }
      if (o.moving()) {
        ++moving;
        EXPECT_GE(o.label, 252) << o.name << " moves but is not labelled as moving";
      }
      EXPECT_FALSE(o.parts.empty());
      for (int k = 0; k < 3; ++k) EXPECT_LT(o.lo[static_cast<std::size_t>(k)], o.hi[static_cast<std::size_t>(k)]);
    }
  }
  for (const char* n : {"car", "truck", "person", "bicyclist", "bicycle", "tree", "pole", "traffic-sign", "building",
                        "vegetation"})
    EXPECT_GT(names.count(n), 0u) << n;
  EXPECT_GT(things, 200u);
  EXPECT_GT(moving, 10u);
}

TEST(Scene, EgoStartsOnTheGroundAndNothingDrivesThroughIt) {
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    const int frames = 20;
    const Scene s = scene_for(seed, frames);
    const SensorPose p0 = s.pose_at(0);
    EXPECT_NEAR(p0.z - s.ground.height_at(p0.x, p0.y), 1.73, 1e-12);
    EXPECT_NEAR(s.ground.height_at(p0.x, p0.y), 0.0, 1e-9);  // the base is shifted so the start is at z = 0
    for (int f = 0; f < frames; ++f) {
      const double t = f / 10.0;
      const SensorPose e = s.pose_at(t);
      EXPECT_EQ(s.ground.semantic_at(e.x, e.y) == semantic::road || s.ground.semantic_at(e.x, e.y) == semantic::lane_marking, true);
      for (const auto& o : s.objects) {
        if (!o.instance) continue;
        const double dx = o.x + o.vx * t - e.x, dy = o.y + o.vy * t - e.y;
        // The ego car is 4.5 m x 1.8 m around the sensor; objects are upright boxes of at most this reach.
        const double r = std::max(o.hi[0] - o.lo[0], o.hi[1] - o.lo[1]) / 2;
        EXPECT_TRUE(std::abs(dx) > r + 2.25 || std::abs(dy) > std::min(r, (o.hi[1] - o.lo[1]) / 2 + 0.3) + 0.9)
            << o.name << " overlaps the ego vehicle in frame " << f;
      }
    }
  }
}

TEST(Scene, ObjectSizesAreRealistic) {
  Rng rng(4);
  for (int i = 0; i < 200; ++i) {
    const SceneObject car = make_car(rng);
    const double l = car.hi[0] - car.lo[0], w = car.hi[1] - car.lo[1], h = car.hi[2] - car.lo[2];
    ASSERT_GE(l, 3.4 - 1e-9);
    ASSERT_LE(l, 5.2 + 1e-9);
    ASSERT_GE(w, 1.5 - 1e-9);
    ASSERT_LE(w, 2.05 + 1e-9);
    ASSERT_GE(h, 1.3 - 1e-9);
    ASSERT_LE(h, 1.9 + 1e-9);
    ASSERT_NEAR(car.lo[2], 0.0, 1e-12);  // stands on the ground
    const SceneObject person = make_pedestrian(rng);
    ASSERT_LE(person.hi[2], 1.96);
    ASSERT_GE(person.hi[2], 1.09);
    ASSERT_LE(person.hi[1] - person.lo[1], 0.8);
  }
  SceneObject c = make_cyclist(rng);
  set_moving(c, 5.0);
  EXPECT_EQ(c.label, semantic::moving_bicyclist);
  EXPECT_NEAR(std::hypot(c.vx, c.vy), 5.0, 1e-12);
  for (const auto& p : c.parts) EXPECT_EQ(p.semantic, semantic::moving_bicyclist);
}

TEST(Scene, InvalidParametersAreUsageErrors) {
  Rng rng(0);
  const auto& v64 = psa::data::sensor_by_name("v64");
  SceneParams p;
  p.max_slope = 0.5;
  EXPECT_THROW(generate_scene(p, v64, 5, rng), psa::UsageError);
  p = {};
  p.parked_fill = -0.1;
  try {
    generate_scene(p, v64, 5, rng);
    FAIL();
  } catch (const psa::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("scene.parked_fill"), std::string::npos) << e.what();
  }
  EXPECT_THROW(generate_scene({}, v64, 0, rng), psa::UsageError);
  // Every field is reachable from the configuration.
  SceneParams q;
  auto binding = scene_params_binding(q);
  EXPECT_EQ(binding.keys().size(), 19u);
}
