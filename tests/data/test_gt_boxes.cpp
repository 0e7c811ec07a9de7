// Finding a frame's GT boxes in each layout (psa-synth boxes/, <name>.boxes.json, KITTI label_2 + calib) and
// reading them as LiDAR-frame boxes.
#include <gtest/gtest.h>

#include "data_test_helpers.hpp"
#include "psa/data/gt_boxes.hpp"
#include "test_support.hpp"

namespace psa::data {
namespace {

namespace fs = std::filesystem;

TEST(GtBoxes, FindsEachLayout) {
  test::TempDir d;
  const fs::path velo = d / "sequences/00/velodyne";
  fs::create_directories(velo);
  fs::create_directories(d / "sequences/00/boxes");
  test::write_bytes(velo / "000003.bin", "");
  FrameRef ref;
  ref.points = velo / "000003.bin";
  EXPECT_FALSE(find_gt_boxes(ref).has_value());
  test::write_bytes(d / "sequences/00/boxes/000003.json", "{\"boxes\": []}");
  auto found = find_gt_boxes(ref);
  ASSERT_TRUE(found.has_value());
  EXPECT_EQ(found->kind, GtBoxSource::Kind::boxes_json);
  EXPECT_EQ(found->file, d / "sequences/00/boxes/000003.json");
  EXPECT_TRUE(read_gt_boxes(*found).empty());

  ref.points = d / "scan_7.pcd.bin";
  test::write_bytes(d / "scan_7.boxes.json", "{\"boxes\": []}");
  EXPECT_EQ(find_gt_boxes(ref)->file, d / "scan_7.boxes.json");
  ref.points = d / "other.bin";
  EXPECT_FALSE(find_gt_boxes(ref).has_value());

  // KITTI object layout: label_2 with calib.
  const fs::path training = d / "kitti/training";
  fs::create_directories(training / "velodyne");
  fs::create_directories(training / "label_2");
  test::write_bytes(training / "velodyne/000000.bin", "");
  test::write_bytes(training / "label_2/000000.txt",
                    "Car 0 0 0 1 2 3 4 1.5 1.6 3.9 0 1.6 20 0\nDontCare -1 -1 -10 1 2 3 4 -1 -1 -1 -1000 -1000 -1000 -10\n"
                    "Cyclist 0 0 0 1 2 3 4 1.7 0.6 1.8 2 1.6 10 0\nBus 0 0 0 1 2 3 4 3 2.5 10 -5 1.6 30 0\n");
  ref.points = training / "velodyne/000000.bin";
  ref.id = "000000";
  // Without the calib the label cannot be placed: an error naming both files.
  test::expect_psa_error([&] { find_gt_boxes(ref); }, {"label_2/000000.txt", "calib/000000.txt"});
  fs::create_directories(training / "calib");
  KittiCalib calib;  // camera = LiDAR rotated into the camera axes, no offsets
  calib.Tr_velo_to_cam << 0, -1, 0, 0, 0, 0, -1, 0, 1, 0, 0, 0;
  for (auto& p : calib.P) p << 700, 0, 600, 0, 0, 700, 180, 0, 0, 0, 1, 0;
  test::write_bytes(training / "calib/000000.txt", kitti_calib_to_text(calib));
  found = find_gt_boxes(ref);
  ASSERT_TRUE(found.has_value());
  EXPECT_EQ(found->kind, GtBoxSource::Kind::kitti_label);
  const auto boxes = read_gt_boxes(*found);
  ASSERT_EQ(boxes.size(), 3u);  // DontCare left out
  EXPECT_EQ(boxes[0].name, "Car");
  EXPECT_EQ(boxes[0].label, 0);
  EXPECT_NEAR(boxes[0].box.cx, 20, 1e-12);     // camera z forward = LiDAR x
  EXPECT_NEAR(boxes[0].box.cy, 0, 1e-12);      // camera x right = LiDAR -y
  EXPECT_NEAR(boxes[0].box.cz, -1.6 + 0.75, 1e-12);  // camera y down = LiDAR -z; centre half a height above the bottom
  EXPECT_EQ(boxes[0].box.l, 3.9);
  EXPECT_EQ(boxes[1].name, "Cyclist");
  EXPECT_EQ(boxes[1].label, 5);
  EXPECT_NEAR(boxes[1].box.cy, -2, 1e-12);
  EXPECT_EQ(boxes[2].name, "Bus");
  EXPECT_EQ(boxes[2].label, -1);  // not a KITTI type
  // A psa-synth boxes file, where present, wins over label_2.
  fs::create_directories(training / "boxes");
  test::write_bytes(training / "boxes/000000.json", "{\"boxes\": []}");
  EXPECT_EQ(find_gt_boxes(ref)->kind, GtBoxSource::Kind::boxes_json);
}

}  // namespace
}  // namespace psa::data
