#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "psa/augment/beam_augment.hpp"
#include "scene_fixture.hpp"

using namespace psa::augment;

TEST(BeamAugment, SameSeedSameOutputAndSensorsFollowWeights) {
  const auto scene = test::synthetic_scene(1);
  BeamAugmentParams params;
  Rng a(9), b(9);
  const auto ra = apply_beam_augmentation(scene, params, a);
  const auto rb = apply_beam_augmentation(scene, params, b);
  EXPECT_TRUE(test::same_scene(ra.scene, rb.scene));
  EXPECT_EQ(ra.sensor, rb.sensor);
  std::map<std::string, int> counts;
  Rng rng(1);
  psa::PointCloud one;
  one.push_back(10, 0, -1, 0);
  const auto tiny = make_scene(one, std::vector<std::int32_t>{-1}, {});
  for (int i = 0; i < 500; ++i) {
    const auto r = apply_beam_augmentation(tiny, params, rng);
    ++counts[r.sensor];
    ASSERT_GE(r.height_m, 1.73 - 0.25);
    ASSERT_LT(r.height_m, 1.73 + 0.02);
  }
  EXPECT_NEAR(counts["v32"] / 500.0, 0.6, 0.07);
  EXPECT_NEAR(counts["v64"] / 500.0, 0.2, 0.06);
  EXPECT_NEAR(counts["o64"] / 500.0, 0.2, 0.06);
}

TEST(BeamAugment, AnySensorOfTheTableAndBadParams) {
  const auto scene = test::synthetic_scene(2);
  BeamAugmentParams params;
  params.sensors = "[o128, nusc32]";
  params.probabilities = {0.0, 1.0};
  Rng rng(3);
  EXPECT_EQ(apply_beam_augmentation(scene, params, rng).sensor, "nusc32");
  params.sensors = "v32,v99";
  EXPECT_THROW(apply_beam_augmentation(scene, params, rng), psa::UsageError);
  params.sensors = "v32";
  EXPECT_THROW(apply_beam_augmentation(scene, params, rng), psa::UsageError);  // 2 weights, 1 sensor
  params.probabilities = {0.0};
  EXPECT_THROW(params.validate(), psa::UsageError);
  params.probabilities = {1.0};
  params.mode = "polar";
  EXPECT_THROW(params.validate(), psa::UsageError);
}

TEST(BeamAugment, ConfigKeysBind) {
  BeamAugmentParams params;
  auto keys = params.bind();
  psa::config::Tree tree;
  tree.set("beam.sensors", "[v64]");
  tree.set("beam.probabilities", "[1]");
  tree.set("beam.mode", "mixed");
  keys.apply(tree, "beam.");
  EXPECT_EQ(params.sensor_names(), std::vector<std::string>{"v64"});
  EXPECT_EQ(params.mode, "mixed");
  tree.set("beam.sensorz", "v32");
  EXPECT_THROW(keys.apply(tree, "beam."), psa::UsageError);
}

TEST(BeamAugment, MixedModePastesSectorsOfOtherSensors) {
  const auto scene = test::synthetic_scene(4, 16, 200, 4000);
  BeamAugmentParams params;
  params.mode = "mixed";
  params.random_height = false;
  Rng a(5), b(5);
  const auto mixed = apply_beam_augmentation(scene, params, a);
  EXPECT_TRUE(test::same_scene(mixed.scene, apply_beam_augmentation(scene, params, b).scene));
  ASSERT_GT(mixed.scene.size(), 0u);
  ASSERT_EQ(mixed.scene.boxes.size(), scene.boxes.size());
  // Every point lies on a beam of one of the three sensors, and at least two sensors contribute.
  std::set<std::string> contributors;
  for (std::size_t i = 0; i < mixed.scene.size(); ++i) {
    const double el = std::atan2(mixed.scene.cloud.z[i], std::hypot(mixed.scene.cloud.x[i], mixed.scene.cloud.y[i]));
    bool on_beam = false;
    for (const char* name : {"v32", "v64", "o64"}) {
      const auto& s = psa::data::sensor_by_name(name);
      const int r = mixed.scene.cloud.ring[i];
      if (r < s.channels && std::abs(s.elevation_rad(r) - el) < 1e-4) on_beam = true, contributors.insert(name);
    }
    ASSERT_TRUE(on_beam) << "point " << i;
  }
  EXPECT_GE(contributors.size(), 2u);
  // No sectors: exactly the base rendering.
  params.mixed_sectors = 0;
  Rng c(5), d(5);
  auto none = apply_beam_augmentation(scene, params, c);
  params.mode = "single";
  auto single = apply_beam_augmentation(scene, params, d);
  EXPECT_EQ(none.sensor, single.sensor);
  EXPECT_EQ(none.scene.size(), single.scene.size());
}
