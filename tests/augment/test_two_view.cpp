#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "psa/augment/two_view.hpp"
#include "scene_fixture.hpp"

using namespace psa::augment;

namespace {
ViewPipeline test_pipeline() {
  return ViewPipeline::from_yaml(R"(view_augmentations:
  - {op: cuboid_crop, min_points: 500}
  - {op: world_flip}
  - {op: world_rotation}
  - {op: world_scaling}
  - {op: local_translation}
  - {op: local_rotation}
  - {op: local_scaling}
  - {op: drop_cuboids}
  - {op: wrap_headings}
  - {op: drop_sparse_boxes, max_points: 5}
)", "test");
}
}  // namespace

TEST(TwoViews, CommonClustersAreInBothViewsAndTheRestMasked) {
  const auto scene = test::synthetic_scene(2, 12, 200, 2000);
  const auto pipeline = test_pipeline();
  int beam_views[2] = {0, 0};
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    Rng rng(frame_seed(seed, "00/000000"));
    const auto v = sample_two_views(scene, pipeline, TwoViewParams{}, rng);
    ASSERT_TRUE(v.beam_view == 0 || v.beam_view == 1);
    ++beam_views[v.beam_view];
    EXPECT_EQ(present_clusters(v.query), v.common_clusters);
    EXPECT_EQ(present_clusters(v.key), v.common_clusters);
    for (int k = 0; k < 2; ++k) {
      const Scene& view = k == 0 ? v.query : v.key;
      ASSERT_EQ(view.boxes.size(), v.common_clusters.size());
      // Re-rendering moves points and box centres by up to half a beam spacing times the range each (v32 at
      // 25 m: 0.29 m), so the beam view is checked with that slack (test_beam_render.cpp measures it).
      EXPECT_GE(test::worst_containment(view, k == v.beam_view ? 0.65 : 1e-4), 0.95) << "view " << k;
    }
    EXPECT_FALSE(v.beam_sensor.empty());
  }
  EXPECT_GT(beam_views[0], 0);
  EXPECT_GT(beam_views[1], 0);
}

TEST(TwoViews, SameSeedAndFrameGiveTheSameViews) {
  const auto scene = test::synthetic_scene(3);
  const auto pipeline = test_pipeline();
  Rng a(frame_seed(5, "00/000001")), b(frame_seed(5, "00/000001")), c(frame_seed(5, "00/000002"));
  const auto va = sample_two_views(scene, pipeline, TwoViewParams{}, a);
  const auto vb = sample_two_views(scene, pipeline, TwoViewParams{}, b);
  const auto vc = sample_two_views(scene, pipeline, TwoViewParams{}, c);
  EXPECT_TRUE(test::same_scene(va.query, vb.query));
  EXPECT_TRUE(test::same_scene(va.key, vb.key));
  EXPECT_EQ(va.common_clusters, vb.common_clusters);
  EXPECT_FALSE(test::same_scene(va.query, vc.query) && test::same_scene(va.key, vc.key));
}

TEST(TwoViews, WithoutBeamAugmentationOrMasking) {
  const auto scene = test::synthetic_scene(4);
  TwoViewParams params;
  params.beam_augmentation = false;
  params.mask_uncommon_clusters = false;
  Rng rng(1);
  const auto v = sample_two_views(scene, test_pipeline(), params, rng);
  EXPECT_EQ(v.beam_view, -1);
  const auto q = present_clusters(v.query);
  EXPECT_TRUE(std::includes(q.begin(), q.end(), v.common_clusters.begin(), v.common_clusters.end()));
  EXPECT_GE(test::worst_containment(v.query), 0.95);
  Scene empty;
  EXPECT_THROW(sample_two_views(empty, test_pipeline(), params, rng), psa::Error);
}
