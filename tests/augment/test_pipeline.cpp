#include <gtest/gtest.h>

#include "psa/augment/pipeline.hpp"
#include "scene_fixture.hpp"

using namespace psa::augment;

namespace {
std::string error_of(const std::string& yaml) {
  try {
    ViewPipeline::from_yaml(yaml, "test.yaml");
  } catch (const psa::UsageError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ViewPipeline, ReferenceOrderOfDigest) {
  const auto p = ViewPipeline::reference();
  EXPECT_EQ(p.ops(), (std::vector<std::string>{"cuboid_crop", "world_flip", "world_rotation", "world_scaling",
                                               "local_translation", "local_rotation", "local_scaling", "drop_cuboids",
                                               "wrap_headings", "drop_sparse_boxes"}));
  EXPECT_NE(p.describe().find("min_points: 20000"), std::string::npos) << p.describe();
}

TEST(ViewPipeline, ReferencePipelineKeepsBoxesWithTheirPoints) {
  const auto p = ViewPipeline::from_yaml(R"(view_augmentations:
  - {op: cuboid_crop, min_points: 1000}
  - {op: world_flip}
  - {op: world_rotation}
  - {op: world_scaling}
  - {op: local_translation}
  - {op: local_rotation}
  - {op: local_scaling}
  - {op: drop_cuboids}
  - {op: wrap_headings}
  - {op: drop_sparse_boxes}
)", "test");
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    auto scene = test::synthetic_scene(seed);
    Rng rng(seed);
    p.apply(scene, rng);
    ASSERT_GE(test::worst_containment(scene), 0.95);
    for (const auto n : box_point_counts(scene)) ASSERT_GT(n, 20u);
    auto again = test::synthetic_scene(seed);
    Rng rng2(seed);
    p.apply(again, rng2);
    ASSERT_TRUE(test::same_scene(scene, again));
  }
}

TEST(ViewPipeline, StepsCanBeDisabledReorderedAndSkippedByProbability) {
  const auto original = test::synthetic_scene(1);
  auto scene = original;
  Rng rng(1);
  ViewPipeline::from_yaml("view_augmentations:\n  - {op: world_rotation, enabled: false}\n"
                          "  - {op: world_scaling, probability: 0}\n", "t")
      .apply(scene, rng);
  EXPECT_TRUE(test::same_scene(scene, original));
  const auto two = ViewPipeline::from_yaml("view_augmentations:\n  - {op: drop_sparse_boxes}\n  - {op: world_flip}\n", "t");
  EXPECT_EQ(two.ops(), (std::vector<std::string>{"drop_sparse_boxes", "world_flip"}));
  const auto custom = ViewPipeline::from_yaml("steps:\n  - {op: wrap_headings}\n", "t", "steps");
  EXPECT_EQ(custom.ops().size(), 1u);
}

TEST(ViewPipeline, BadConfigsNameTheProblem) {
  EXPECT_NE(error_of("view_augmentations:\n  - {op: world_spin}\n").find("unknown op 'world_spin'; known: cuboid_crop"),
            std::string::npos);
  const auto unknown_key = error_of("view_augmentations:\n  - {op: world_scaling, lo: 0.9}\n");
  EXPECT_NE(unknown_key.find("view_augmentations[0]"), std::string::npos) << unknown_key;
  EXPECT_NE(unknown_key.find("lo"), std::string::npos) << unknown_key;
  EXPECT_NE(error_of("view_augmentations:\n  - {op: world_scaling, low: 1.1, high: 1.0}\n").find("scale range"),
            std::string::npos);
  EXPECT_NE(error_of("view_augmentations:\n  - {op: world_flip, probability: 2}\n").find("outside [0, 1]"),
            std::string::npos);
  EXPECT_NE(error_of("view_augmentations:\n  - {op: world_rotation, max_angle_rad: abc}\n"), "");
  EXPECT_NE(error_of("other: 1\n").find("expected a list"), std::string::npos);
  EXPECT_NE(error_of("view_augmentations: [{op: x\n").find("YAML error"), std::string::npos);
  EXPECT_NE(error_of("view_augmentations:\n  - {low: 1}\n").find("needs 'op"), std::string::npos);
  EXPECT_THROW(ViewPipeline::from_file("/nonexistent/pipeline.yaml"), psa::Error);
}

TEST(ViewPipeline, InvalidSceneIsAnError) {
  Scene empty;
  Rng rng(1);
  EXPECT_THROW(ViewPipeline::reference().apply(empty, rng), psa::Error);
}
