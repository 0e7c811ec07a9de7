#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "psa/augment/scan_rings.hpp"
#include "psa/augment/scene.hpp"
#include "psa/data/frame.hpp"
#include "scene_fixture.hpp"
#include "test_support.hpp"

using namespace psa::augment;

namespace {
psa::PointCloud three_points() {
  psa::PointCloud c;
  c.push_back(5, 0, 0, 0.1f);
  c.push_back(5.1f, 0, 0, 0.2f);
  c.push_back(-5, 0, 0, 0.3f);
  return c;
}
}  // namespace

TEST(AugmentScene, ClustersWithoutBoxesBecomeNoCluster) {
  const std::vector<std::int32_t> labels{3, 4, -2};
  const auto scene = make_scene(three_points(), labels, {{3, psa::Box3D{5, 0, 0, 1, 1, 1, 0}}});
  EXPECT_EQ(scene.cluster, (std::vector<std::int32_t>{3, kNoCluster, kNoCluster}));
  EXPECT_EQ(box_point_counts(scene), std::vector<std::size_t>{1});
  EXPECT_EQ(present_clusters(scene), std::vector<std::int32_t>{3});
}

TEST(AugmentScene, BadInputsAreClearErrors) {
  const std::vector<std::int32_t> two{0, 0};
  try {
    make_scene(three_points(), two, {}, {"f.bin", "00/000001"});
    FAIL() << "size mismatch accepted";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("labels has 2 entries, cloud has 3 points"), std::string::npos) << e.what();
    EXPECT_EQ(e.context().frame, "00/000001");
  }
  const std::vector<std::int32_t> labels{0, 0, 0};
  // A box whose cluster has no points.
  EXPECT_THROW(make_scene(three_points(), labels, {{0, {}}, {7, {}}}), psa::Error);
  // Two boxes for one cluster.
  EXPECT_THROW(make_scene(three_points(), labels, {{0, {}}, {0, {}}}), psa::Error);
  // Non-finite box.
  EXPECT_THROW(make_scene(three_points(), labels, {{0, psa::Box3D{std::nan(""), 0, 0, 1, 1, 1, 0}}}), psa::Error);
  // NaN point.
  auto cloud = three_points();
  cloud.y[1] = std::numeric_limits<float>::quiet_NaN();
  try {
    make_scene(cloud, labels, {});
    FAIL() << "NaN accepted";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("point 1 is not finite"), std::string::npos) << e.what();
  }
  // Empty scene.
  EXPECT_THROW(make_scene(psa::PointCloud{}, std::vector<std::int32_t>{}, {}), psa::Error);
}

TEST(AugmentScene, KeepPointsKeepsEveryChannel) {
  auto scene = make_scene(three_points(), std::vector<std::int32_t>{0, -1, 0}, {{0, psa::Box3D{0, 0, 0, 20, 1, 1, 0}}});
  scene.cloud.ring = {1, 2, 3};
  const std::vector<std::uint32_t> keep{2, 0};
  keep_points(scene, keep);
  ASSERT_EQ(scene.size(), 2u);
  EXPECT_FLOAT_EQ(scene.cloud.x[0], -5);
  EXPECT_FLOAT_EQ(scene.cloud.intensity[1], 0.1f);
  EXPECT_EQ(scene.cloud.ring, (std::vector<std::uint16_t>{3, 1}));
  EXPECT_EQ(scene.cluster, (std::vector<std::int32_t>{0, 0}));
}

TEST(AugmentScene, ScanOrderRingsOfRealKittiFrame) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  psa::data::FrameRef ref;
  ref.points = bin;
  ref.format = psa::data::FrameFormat::kitti;
  const auto frame = psa::data::read_frame(ref);
  const auto rings = rings_from_scan_order(frame.cloud);
  ASSERT_EQ(rings.size(), frame.cloud.size());
  EXPECT_EQ(rings.back(), 63);  // the HDL-64E has 64 rings
  // Ring 0 is the top beam: its points sit higher (in elevation) than the last ring's.
  double top = 0, bottom = 0;
  std::size_t nt = 0, nb = 0;
  for (std::size_t i = 0; i < rings.size(); ++i) {
    const double el = std::atan2(frame.cloud.z[i], std::hypot(frame.cloud.x[i], frame.cloud.y[i]));
    if (rings[i] == 0) top += el, ++nt;
    if (rings[i] == 63) bottom += el, ++nb;
  }
  EXPECT_GT(top / nt, bottom / nb + 0.3);
  // A cloud not in scan order: alternating just below and just above +x looks like 100 ring starts.
  psa::PointCloud zigzag;
  for (int i = 0; i < 200; ++i) zigzag.push_back(10, i % 2 ? 0.1f : -0.1f, 0, 0);
  EXPECT_TRUE(rings_from_scan_order(zigzag).empty());
  EXPECT_EQ(rings_from_scan_order(zigzag, 200).back(), 100);
}
