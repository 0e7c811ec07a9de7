// One frame through the box stage: grouping by cluster id, one record per id, filters with the local ground,
// non-finite points left out, and the parameter binding.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "boxes_test_util.hpp"
#include "psa/common/cache/cache_header.hpp"
#include "psa/common/error.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"

using namespace psa::preprocess;
using psa::test::deg;

namespace {

struct Scene {
  psa::PointCloud cloud;
  std::vector<std::int32_t> labels;
  void add(float x, float y, float z, std::int32_t label) {
    cloud.push_back(x, y, z, 0.5f);
    labels.push_back(label);
  }
};

// Ground at z = -1.7; cluster 0 a car seen as an L at 30 degrees; 1 a blob floating at 2 m; 2 has no points;
// 3 has five points; some noise and a NaN point labelled 0.
Scene make_scene() {
  Scene s;
  for (int i = -30; i <= 30; ++i)
    for (int j = -30; j <= 30; ++j) s.add(0.5f * i, 0.5f * j, -1.7f, -2);
  const auto car = psa::test::rectangle_outline(8, 4, 4.4, 1.8, deg(30), 40, false);
  for (int layer = 0; layer < 8; ++layer)
    for (std::size_t i = 0; i < car.size(); ++i) s.add(car.x[i], car.y[i], -1.6f + 0.18f * layer, 0);
  const auto blob = psa::test::random_blob(-6, -6, 0.8, 60, 1);
  for (std::size_t i = 0; i < blob.size(); ++i) s.add(blob.x[i], blob.y[i], 2.0f + 0.01f * (i % 50), 1);
  for (int i = 0; i < 5; ++i) s.add(3.f, -8.f + 0.1f * i, -1.f, 3);
  for (int i = 0; i < 7; ++i) s.add(-10.f + i, 10.f, 0.f, -1);
  s.add(std::numeric_limits<float>::quiet_NaN(), 4, -1, 0);
  return s;
}

}  // namespace

TEST(FrameBoxes, OneRecordPerClusterIdWithTags) {
  const Scene s = make_scene();
  FrameBoxesParams p;
  p.filters = cluster_filter_preset("psa");
  p.filter_preset = "psa";
  FrameBoxer boxer(p);
  const FrameBoxes out = boxer.run(s.cloud, s.labels);
  ASSERT_EQ(out.records.size(), 4u);
  EXPECT_EQ(out.ground_points, 61u * 61u);
  for (std::int32_t c = 0; c < 4; ++c) EXPECT_EQ(out.records[c].cluster, c);
  const auto& car = out.records[0];
  EXPECT_TRUE(car.accepted()) << car.tag << " " << car.reason;
  EXPECT_EQ(car.points, 8u * 82u);  // the NaN point is left out
  EXPECT_EQ(car.method, "lshape-closeness");
  EXPECT_NEAR(car.box.yaw, deg(30), 1e-6);
  EXPECT_NEAR(car.box.l, 4.4, 1e-4);
  EXPECT_NEAR(car.box.w, 1.8, 1e-4);
  EXPECT_NEAR(car.box.cx, 8, 1e-4);
  EXPECT_NEAR(car.box.cz, -1.6 + 0.5 * 7 * 0.18, 1e-5);
  EXPECT_EQ(out.records[1].tag, reject::floating);
  EXPECT_NE(out.records[1].reason.find("above the ground"), std::string::npos);
  EXPECT_EQ(out.records[2].tag, reject::too_few_pts);
  EXPECT_EQ(out.records[2].points, 0u);
  EXPECT_EQ(out.records[3].tag, reject::too_few_pts);
  EXPECT_EQ(out.records[3].reason, "5 points < 10");
  EXPECT_EQ(out.accepted, 1u);
  EXPECT_EQ(out.tag_counts.at("too_few_pts"), 2u);
  EXPECT_EQ(out.tag_counts.at("floating"), 1u);
  for (const auto& r : out.records) {
    for (double v : {r.box.cx, r.box.cy, r.box.cz, r.box.l, r.box.w, r.box.h, r.box.yaw}) EXPECT_TRUE(std::isfinite(v));
  }
}

TEST(FrameBoxes, GroundBottomAndMethodsAndNoGround) {
  Scene s = make_scene();
  FrameBoxesParams p;
  p.fit.z_range = "ground";
  p.fit.method = "minarea";
  const FrameBoxes out = FrameBoxer(p).run(s.cloud, s.labels);
  EXPECT_NEAR(out.records[0].box.cz - out.records[0].box.h / 2, -1.7, 1e-5);
  EXPECT_EQ(out.records[0].method, "minarea");
  // Without ground points the ground tests cannot run: the floating blob is no longer rejected as such.
  for (auto& l : s.labels)
    if (l == -2) l = -1;
  const FrameBoxes no_ground = FrameBoxer(FrameBoxesParams{}).run(s.cloud, s.labels);
  EXPECT_EQ(no_ground.ground_points, 0u);
  EXPECT_TRUE(no_ground.records[1].accepted()) << no_ground.records[1].tag;
}

TEST(FrameBoxes, EmptyFrameAndBadLabels) {
  const psa::PointCloud empty;
  EXPECT_TRUE(FrameBoxer(FrameBoxesParams{}).run(empty, {}).records.empty());
  Scene s = make_scene();
  std::vector<std::int32_t> short_labels(s.labels.begin(), s.labels.end() - 1);
  try {
    FrameBoxer(FrameBoxesParams{}).run(s.cloud, short_labels);
    FAIL();
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("labels has " + std::to_string(s.labels.size() - 1) + " entries, cloud has " +
                                         std::to_string(s.labels.size()) + " points"),
              std::string::npos)
        << e.what();
  }
  s.labels[10] = -3;
  EXPECT_THROW(FrameBoxer(FrameBoxesParams{}).run(s.cloud, s.labels), psa::Error);
}

TEST(FrameBoxes, ParametersBindAndHash) {
  FrameBoxesParams p;
  EXPECT_EQ(p.filter_preset, "modest");
  EXPECT_DOUBLE_EQ(p.filters.max_box_volume, 120);
  auto bound = bind_params(p);
  ASSERT_EQ(bound.size(), 3u);
  const auto tree = psa::config::Tree::from_yaml_string(
      "fit:\n  method: pca\n  angle_step_deg: 0.5\nfilters:\n  min_points: 30\nground:\n  neighbours: 8\n", "test");
  std::vector<std::pair<std::string, const psa::config::Params*>> check;
  for (auto& [prefix, params] : bound) check.emplace_back(prefix, &params);
  EXPECT_NO_THROW(psa::config::Params::check_unknown(tree, check));
  const std::uint64_t before = psa::cache::hash_params(p.canonical_text());
  for (auto& [prefix, params] : bound) params.apply(tree, prefix);
  EXPECT_EQ(p.fit.method, "pca");
  EXPECT_DOUBLE_EQ(p.fit.angle_step_deg, 0.5);
  EXPECT_EQ(p.filters.min_points, 30);
  EXPECT_EQ(p.ground.neighbours, 8);
  EXPECT_NE(psa::cache::hash_params(p.canonical_text()), before);
  EXPECT_NE(p.canonical_text().find("filter_preset: modest"), std::string::npos);
  const auto bad = psa::config::Tree::from_yaml_string("fit:\n  method: ransac\n", "test");
  EXPECT_THROW(bound[0].second.apply(bad, "fit."), psa::UsageError);
  p.ground.neighbours = 0;
  EXPECT_THROW(FrameBoxer{p}, psa::UsageError);
}
