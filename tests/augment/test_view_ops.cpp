#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>

#include "psa/augment/view_ops.hpp"
#include "scene_fixture.hpp"

using namespace psa::augment;

namespace {

double distance(const Scene& s, std::size_t i, std::size_t j) {
  return std::hypot(s.cloud.x[i] - s.cloud.x[j], s.cloud.y[i] - s.cloud.y[j], s.cloud.z[i] - s.cloud.z[j]);
}

using Op = std::function<void(Scene&, Rng&)>;

std::vector<std::pair<std::string, Op>> all_ops() {
  CuboidCropParams crop;
  crop.min_points = 500;
  return {
      {"cuboid_crop", [crop](Scene& s, Rng& r) { random_cuboid_crop(s, crop, r); }},
      {"world_flip", [](Scene& s, Rng& r) { world_flip(s, 0.5, 0.5, r); }},
      {"world_rotation", [](Scene& s, Rng& r) { world_rotation(s, std::numbers::pi / 4, r); }},
      {"world_scaling", [](Scene& s, Rng& r) { world_scaling(s, 0.95, 1.05, r); }},
      {"local_translation", [](Scene& s, Rng& r) { local_translation(s, 0.3, r); }},
      {"local_rotation", [](Scene& s, Rng& r) { local_rotation(s, std::numbers::pi / 4, r); }},
      {"local_scaling", [](Scene& s, Rng& r) { local_scaling(s, 0.95, 1.05, r); }},
      {"drop_cuboids", [](Scene& s, Rng& r) { drop_cuboids(s, DropCuboidsParams{}, r); }},
      {"wrap_headings", [](Scene& s, Rng&) { wrap_headings(s); }},
      {"drop_sparse_boxes", [](Scene& s, Rng&) { drop_sparse_boxes(s, 20); }},
  };
}

}  // namespace

TEST(ViewOps, EveryBoxKeepsItsPointsAfterEveryOperation) {
  for (std::uint64_t seed = 0; seed < 12; ++seed) {
    auto scene = test::synthetic_scene(seed);
    Rng rng(seed + 100);
    ASSERT_EQ(test::worst_containment(scene), 1.0);
    for (const auto& [name, op] : all_ops()) {
      op(scene, rng);
      ASSERT_GE(test::worst_containment(scene), 0.95) << name << " seed " << seed;
    }
  }
}

TEST(ViewOps, ContainmentCheckCanFail) {
  // Moving points without their box must be caught by the containment measure the test above relies on.
  auto scene = test::synthetic_scene(1);
  for (std::size_t i = 0; i < scene.size(); ++i)
    if (scene.cluster[i] == scene.boxes[0].cluster) scene.cloud.x[i] += 5;
  EXPECT_LT(test::worst_containment(scene), 0.5);
}

TEST(ViewOps, FlipsAndRotationsPreserveCountAndDistances) {
  const auto original = test::synthetic_scene(3);
  for (int k = 0; k < 4; ++k) {
    auto scene = original;
    Rng rng(k);
    if (k == 0) world_flip(scene, 1.0, 0.0, rng);
    if (k == 1) world_flip(scene, 0.0, 1.0, rng);
    if (k == 2) world_rotation(scene, std::numbers::pi / 4, rng);
    if (k == 3) local_rotation(scene, std::numbers::pi / 4, rng);
    ASSERT_EQ(scene.size(), original.size());
    bool moved = false;
    for (std::size_t i = 0; i < scene.size(); i += 7) {
      moved |= scene.cloud.x[i] != original.cloud.x[i] || scene.cloud.y[i] != original.cloud.y[i];
      if (k == 3) {
        // Local rotation is rigid within each cluster.
        const std::size_t j = i + 1;
        if (j < scene.size() && scene.cluster[i] >= 0 && scene.cluster[i] == scene.cluster[j]) {
          ASSERT_NEAR(distance(scene, i, j), distance(original, i, j), 1e-4);
        }
      } else {
        const std::size_t j = (i * 31 + 5) % scene.size();
        ASSERT_NEAR(distance(scene, i, j), distance(original, i, j), 1e-4);
      }
    }
    EXPECT_TRUE(moved) << "op " << k << " left the scene unchanged";
  }
}

TEST(ViewOps, FlipTransformsHeadings) {
  auto scene = test::synthetic_scene(5);
  const double yaw = scene.boxes[0].box.yaw;
  Rng rng(1);
  world_flip(scene, 1.0, 0.0, rng);
  EXPECT_NEAR(scene.boxes[0].box.yaw, -yaw, 1e-12);
  world_flip(scene, 0.0, 1.0, rng);
  EXPECT_NEAR(scene.boxes[0].box.yaw, std::numbers::pi + yaw, 1e-12);
  wrap_headings(scene);
  EXPECT_GE(scene.boxes[0].box.yaw, -std::numbers::pi);
  EXPECT_LT(scene.boxes[0].box.yaw, std::numbers::pi);
}

TEST(ViewOps, WorldScalingScalesBoxesAndPoints) {
  auto scene = test::synthetic_scene(6);
  const auto before = scene;
  Rng rng(2);
  world_scaling(scene, 1.02, 1.02, rng);
  EXPECT_NEAR(scene.boxes[1].box.l, before.boxes[1].box.l * 1.02, 1e-12);
  EXPECT_NEAR(scene.cloud.z[3], before.cloud.z[3] * 1.02f, 1e-5);
}

TEST(ViewOps, CuboidCropKeepsEnoughPointsOrLeavesSceneAlone) {
  auto scene = test::synthetic_scene(7);
  const auto n = scene.size();
  Rng rng(4);
  CuboidCropParams p;
  p.min_points = 800;
  random_cuboid_crop(scene, p, rng);
  EXPECT_GT(scene.size(), 800u);
  EXPECT_LE(scene.size(), n);
  EXPECT_FALSE(present_clusters(scene).empty());
  // The reference's 20000-point floor cannot be met by a 2700-point scene: nothing changes.
  auto small = test::synthetic_scene(7);
  random_cuboid_crop(small, CuboidCropParams{}, rng);
  EXPECT_EQ(small.size(), n);
}

TEST(ViewOps, DropCuboidsRemovesPointsInsideAtMostFiveCuboids) {
  std::size_t total_removed = 0;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    auto scene = test::synthetic_scene(seed);
    const auto n = scene.size();
    Rng rng(seed);
    drop_cuboids(scene, DropCuboidsParams{}, rng);
    ASSERT_LE(scene.size(), n);
    total_removed += n - scene.size();
  }
  EXPECT_GT(total_removed, 0u);
  auto scene = test::synthetic_scene(1);
  Rng rng(1);
  DropCuboidsParams none;
  none.max_cuboids = 0;
  const auto n = scene.size();
  drop_cuboids(scene, none, rng);
  EXPECT_EQ(scene.size(), n);
}

TEST(ViewOps, SparseBoxesAreDroppedAndTheirPointsUnclustered) {
  auto scene = test::synthetic_scene(8, 3, 30, 100);
  // Keep 20 points of the first cluster and 21 of the second.
  std::vector<std::uint32_t> keep;
  int seen[2] = {0, 0};
  for (std::uint32_t i = 0; i < scene.size(); ++i) {
    const int c = scene.cluster[i] - 10;
    if (c == 0 || c == 1) {
      if (seen[c] >= 20 + c) continue;
      ++seen[c];
    }
    keep.push_back(i);
  }
  keep_points(scene, keep);
  EXPECT_EQ(drop_sparse_boxes(scene, 20), 1u);
  ASSERT_EQ(scene.boxes.size(), 2u);
  EXPECT_EQ(scene.boxes[0].cluster, 11);
  for (const auto id : scene.cluster) EXPECT_NE(id, 10);
}

TEST(ViewOps, SameSeedSameOutput) {
  auto a = test::synthetic_scene(9), b = test::synthetic_scene(9);
  Rng ra(77), rb(77);
  for (const auto& [name, op] : all_ops()) {
    op(a, ra);
    op(b, rb);
    ASSERT_TRUE(test::same_scene(a, b)) << name;
  }
}

TEST(ViewOps, OperationsOnEmptyScenesDoNotCrash) {
  Scene empty;
  Rng rng(1);
  for (const auto& [name, op] : all_ops()) {
    op(empty, rng);
    EXPECT_TRUE(empty.empty()) << name;
  }
}
