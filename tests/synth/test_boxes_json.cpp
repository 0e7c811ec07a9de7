#include <gtest/gtest.h>

#include "psa/common/error.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

using psa::data::GtBox;
using psa::data::parse_boxes_json;

namespace {
void expect_error(const std::string& text, const std::string& fragment) {
  try {
    parse_boxes_json(text, "f.json");
    FAIL() << "expected an error mentioning " << fragment;
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_EQ(e.context().file, "f.json");
  }
}
}  // namespace

TEST(BoxesJson, RoundTripIsExact) {
  psa::test::TempDir tmp;
  std::vector<GtBox> boxes(2);
  boxes[0].box = {1.0 / 3, -2.5, -0.9451, 4.123456789, 1.7, 1.5, -0.2808};
  boxes[0].label = 10;
  boxes[0].instance = 7;
  boxes[0].points = 812;
  boxes[0].name = "car";
  boxes[1].box = {10, 20, 0, 0.5, 0.6, 1.8, 3.1};
  boxes[1].label = 254;
  const auto path = tmp / "b.json";
  psa::data::write_boxes_json(path, boxes, {{"frame", "00/000001"}});
  const auto back = psa::data::read_boxes_json(path);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].box.cx, boxes[0].box.cx);
  EXPECT_EQ(back[0].box.l, boxes[0].box.l);
  EXPECT_EQ(back[0].box.yaw, boxes[0].box.yaw);
  EXPECT_EQ(back[0].label, 10);
  EXPECT_EQ(back[0].instance, 7);
  EXPECT_EQ(back[0].points, 812);
  EXPECT_EQ(back[0].name, "car");
  EXPECT_EQ(back[1].instance, -1);
  EXPECT_EQ(back[1].points, -1);
  const std::string text = psa::test::read_bytes(path);
  EXPECT_NE(text.find("\"frame\": \"00/000001\""), std::string::npos);
  EXPECT_EQ(text, psa::data::boxes_to_json(boxes, {{"frame", "00/000001"}}));  // deterministic
}

TEST(BoxesJson, EmptyListIsValid) {
  EXPECT_TRUE(parse_boxes_json(psa::data::boxes_to_json({})).empty());
}

TEST(BoxesJson, MalformedDocumentsAreRejected) {
  expect_error("{\"boxes\": [", "invalid JSON");
  expect_error("[]", "top-level \"boxes\" list");
  expect_error("{\"boxes\": [1]}", "box 0 is not an object");
  expect_error("{\"boxes\": [{\"center\": [1, 2], \"lwh\": [1, 1, 1], \"yaw\": 0}]}", "\"center\" must be a list of 3");
  expect_error("{\"boxes\": [{\"center\": [1, 2, 3], \"yaw\": 0}]}", "missing \"lwh\"");
  expect_error("{\"boxes\": [{\"center\": [1, 2, 3], \"lwh\": [1, -1, 1], \"yaw\": 0}]}", "negative size");
  expect_error("{\"boxes\": [{\"center\": [1, 2, 3], \"lwh\": [1, 1, 1]}]}", "\"yaw\"");
  expect_error("{\"boxes\": [{\"center\": [1, \"a\", 3], \"lwh\": [1, 1, 1], \"yaw\": 0}]}", "3 numbers");
  psa::test::TempDir tmp;
  EXPECT_THROW(psa::data::read_boxes_json(tmp / "missing.json"), psa::Error);
}

TEST(BoxesJson, ReadsTheRealKittiConventionAndItsCountsMatchThePoints) {
  PSA_REQUIRE_REAL_FRAME(json, "kitti_obj_000008_fov.boxes.json");
  PSA_REQUIRE_REAL_FRAME(bin, "kitti_obj_000008_fov.bin");
  const auto boxes = psa::data::read_boxes_json(json);
  ASSERT_EQ(boxes.size(), 6u);
  EXPECT_EQ(boxes[0].points, 1325);
  EXPECT_EQ(boxes[0].label, 2);
  EXPECT_TRUE(boxes[0].name.empty());
  EXPECT_NEAR(boxes[0].box.cx, 3.9703, 1e-9);
  EXPECT_NEAR(boxes[0].box.l, 3.23, 1e-9);
  // Same convention as ours: counting the cloud's points inside each box reproduces the stored count.
  const auto cloud = psa::data::read_kitti_bin(bin);
  for (const auto& b : boxes) {
    std::int64_t n = 0;
    for (std::size_t i = 0; i < cloud.size(); ++i) n += b.box.contains(cloud.x[i], cloud.y[i], cloud.z[i]);
    EXPECT_EQ(n, b.points);
  }
}

TEST(BoxesJson, ReadsTheNuscenesFileWithNames) {
  PSA_REQUIRE_REAL_FRAME(json, "nuscenes_LIDAR_TOP_1532402927647951.boxes.json");
  const auto boxes = psa::data::read_boxes_json(json);
  ASSERT_EQ(boxes.size(), 69u);
  EXPECT_EQ(boxes[0].name, "pedestrian");
  EXPECT_EQ(boxes[0].label, 7);
}
