// Matching GT boxes to clusters, the per-class summary, and where GT box files are found.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "psa/common/error.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::preprocess;

namespace {

psa::data::GtBox gt_box(double cx, double cy, double l, double w, double yaw, const std::string& name) {
  psa::data::GtBox g;
  g.box.cx = cx, g.box.cy = cy, g.box.cz = -1, g.box.l = l, g.box.w = w, g.box.h = 1.6, g.box.yaw = yaw;
  g.name = name;
  g.label = 10;
  return g;
}

}  // namespace

TEST(BoxEval, MatchesTheClusterWithMostPointsInside) {
  psa::PointCloud cloud;
  std::vector<std::int32_t> labels;
  // 80 points of cluster 4 and 20 of cluster 7 inside a car box at (10, 0); 30 ground points too.
  for (int i = 0; i < 80; ++i) cloud.push_back(8.5f + 0.035f * i, -0.5f, -1.f, 0), labels.push_back(4);
  for (int i = 0; i < 20; ++i) cloud.push_back(11.f, -0.8f + 0.08f * i, -0.5f, 0), labels.push_back(7);
  for (int i = 0; i < 30; ++i) cloud.push_back(9.f + 0.05f * i, 0.5f, -1.75f, 0), labels.push_back(-2);
  // A pedestrian box with only 10 points of cluster 9: matched but not counted.
  for (int i = 0; i < 10; ++i) cloud.push_back(-5.f, 3.f + 0.02f * i, -1.f, 0), labels.push_back(9);
  std::vector<psa::cache::BoxRecord> boxes(3);
  boxes[0].cluster = 4, boxes[0].box = gt_box(10, 0, 4, 2, 0.1, "").box;
  boxes[1].cluster = 7, boxes[1].tag = "floating";
  boxes[2].cluster = 9, boxes[2].box = gt_box(-5, 3.1, 0.6, 0.5, 0, "").box;
  const std::vector<psa::data::GtBox> gt{gt_box(10, 0, 4, 2, std::numbers::pi + 0.12, "car"),
                                         gt_box(-5, 3.1, 0.7, 0.6, 1.0, "pedestrian"), gt_box(40, 40, 2, 2, 0, "")};
  const auto m = match_gt_boxes(cloud, labels, boxes, gt);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0].cluster, 4);
  EXPECT_EQ(m[0].gt_points, 130u);
  EXPECT_EQ(m[0].matched_points, 80u);
  EXPECT_TRUE(m[0].counted);
  EXPECT_TRUE(m[0].accepted);
  EXPECT_NEAR(m[0].yaw_error_180_deg, 0.02 * 180 / std::numbers::pi, 1e-9);
  EXPECT_GT(m[0].bev_iou, 0.95);
  EXPECT_EQ(m[1].cluster, 9);
  EXPECT_FALSE(m[1].counted);
  EXPECT_EQ(m[2].cluster, -1);
  EXPECT_EQ(m[2].cls, "label_10");
  EXPECT_FALSE(m[2].counted);

  const auto s = summarize_matches(m);
  ASSERT_EQ(s.count("car"), 1u);
  EXPECT_EQ(s.count("pedestrian"), 0u);
  EXPECT_EQ(s.at("all").objects, 1u);
  EXPECT_EQ(s.at("car").accepted, 1u);
  EXPECT_DOUBLE_EQ(s.at("car").median_iou, m[0].bev_iou);
  const std::vector<std::int32_t> short_labels(3, 0);
  EXPECT_THROW(match_gt_boxes(cloud, short_labels, boxes, gt), psa::Error);
}

TEST(BoxEval, MediansOverObjects) {
  std::vector<GtMatch> m(4);
  const double iou[4] = {0.9, 0.5, 0.7, 0.1};
  for (int i = 0; i < 4; ++i) {
    m[i].cls = i < 3 ? "car" : "truck";
    m[i].counted = true;
    m[i].bev_iou = iou[i];
    m[i].yaw_error_180_deg = i;
    m[i].yaw_error_90_deg = 0.5 * i;
  }
  const auto s = summarize_matches(m);
  EXPECT_DOUBLE_EQ(s.at("car").median_iou, 0.7);
  EXPECT_DOUBLE_EQ(s.at("car").median_yaw_180_deg, 1.0);
  EXPECT_DOUBLE_EQ(s.at("all").median_iou, 0.6);  // even count: the mean of the middle two
  EXPECT_DOUBLE_EQ(s.at("all").median_yaw_90_deg, 0.75);
  EXPECT_EQ(s.at("truck").objects, 1u);
}

TEST(BoxEval, OracleGivesEachMatchedClusterItsGtBoxAndRejectsTheRest) {
  psa::PointCloud cloud;
  std::vector<std::int32_t> labels;
  // Cluster 4: 80 points in the car box (and 5 of cluster 7 there too, outvoted). Cluster 7: 10 points in the person
  // box and 40 outside it (a wall the person stands by), so that box holds only 20 % of it. Cluster 2: a bush far
  // from every GT box. Ground points (-2) are never a cluster.
  for (int i = 0; i < 80; ++i) cloud.push_back(8.5f + 0.035f * i, -0.5f, -1.f, 0), labels.push_back(4);
  for (int i = 0; i < 10; ++i) cloud.push_back(-5.f, 2.9f + 0.02f * i, -1.f, 0), labels.push_back(7);
  for (int i = 0; i < 40; ++i) cloud.push_back(-4.f + 0.1f * i, 5.f, -0.5f, 0), labels.push_back(7);
  for (int i = 0; i < 30; ++i) cloud.push_back(-20.f, 10.f + 0.05f * i, -1.f, 0), labels.push_back(2);
  for (int i = 0; i < 30; ++i) cloud.push_back(9.f + 0.05f * i, 0.5f, -1.75f, 0), labels.push_back(-2);
  std::vector<psa::cache::BoxRecord> boxes(3);
  boxes[0].cluster = 4, boxes[0].points = 80, boxes[0].box = gt_box(10.3, 0.2, 3, 2.5, 0.4, "").box, boxes[0].tag = "floating";
  boxes[1].cluster = 7, boxes[1].points = 50, boxes[1].box = gt_box(-4, 4, 5, 3, 0, "").box;
  boxes[2].cluster = 2, boxes[2].points = 30;
  const std::vector<psa::data::GtBox> gt{gt_box(10, 0, 4, 2, 0.1, "car"), gt_box(-5, 3, 0.6, 0.5, 0, "person")};
  const auto out = oracle_gt_records(cloud, labels, boxes, gt);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].cluster, 4);
  EXPECT_TRUE(out[0].accepted()) << "a rejected fit still gets the GT box";
  EXPECT_EQ(out[0].method, "gt-oracle");
  EXPECT_DOUBLE_EQ(out[0].box.cx, 10);
  EXPECT_DOUBLE_EQ(out[0].box.yaw, 0.1);
  EXPECT_DOUBLE_EQ(out[0].box.l, 4);
  EXPECT_TRUE(out[0].reason.empty());
  EXPECT_EQ(out[1].tag, "no_gt");
  EXPECT_NE(out[1].reason.find("10 of the cluster's 50"), std::string::npos) << out[1].reason;
  EXPECT_EQ(out[2].tag, "no_gt");
  EXPECT_DOUBLE_EQ(out[1].box.cx, -4) << "a rejected record keeps its fitted box";
  // A lower share gives cluster 7 the person box.
  OracleParams loose;
  loose.min_cluster_share = 0.1;
  const auto loose_out = oracle_gt_records(cloud, labels, boxes, gt, loose);
  EXPECT_TRUE(loose_out[1].accepted());
  EXPECT_DOUBLE_EQ(loose_out[1].box.l, 0.6);
  // No GT box: everything rejected; no record: nothing out.
  for (const auto& r : oracle_gt_records(cloud, labels, boxes, {})) EXPECT_EQ(r.tag, "no_gt");
  EXPECT_TRUE(oracle_gt_records(cloud, labels, {}, gt).empty());
  labels.pop_back();
  EXPECT_THROW(oracle_gt_records(cloud, labels, boxes, gt), psa::Error);
}

TEST(YawError, WrapsModuloHalfAndQuarterTurns) {
  const double d = std::numbers::pi / 180;
  EXPECT_NEAR(yaw_error_mod180_deg(10 * d, 190 * d), 0, 1e-9);
  EXPECT_NEAR(yaw_error_mod180_deg(5 * d, 175 * d), 10, 1e-9);
  EXPECT_NEAR(yaw_error_mod180_deg(-80 * d, 80 * d), 20, 1e-9);
  EXPECT_NEAR(yaw_error_mod180_deg(0, 90 * d), 90, 1e-9);
  EXPECT_NEAR(yaw_error_mod90_deg(0, 90 * d), 0, 1e-9);
  EXPECT_NEAR(yaw_error_mod90_deg(3 * d, 87 * d), 6, 1e-9);
  EXPECT_NEAR(yaw_error_mod90_deg(0, 45 * d), 45, 1e-9);
}
