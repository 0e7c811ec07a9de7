// psa-synth's KITTI object export: the virtual camera, the class mapping, truncation, occlusion from the rays and
// DontCare for objects with too few points, on hand-built frames; and psa-synth --kitti end to end (files, ids,
// determinism, boxes that convert back to the GT boxes).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "expect_error.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/box_overlap.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/gt_boxes.hpp"
#include "psa/data/kitti.hpp"
#include "psa/synth/kitti_export.hpp"
#include "psa/synth/semantic_ids.hpp"
#include "test_support.hpp"

namespace psa::synth {
namespace {

namespace fs = std::filesystem;

data::GtBox car_box(double x, double y, std::int64_t instance, std::int64_t points) {
  data::GtBox g;
  g.box = {x, y, -0.98, 4.0, 1.7, 1.5, 0.0};
  g.label = semantic::car;
  g.instance = instance;
  g.points = points;
  return g;
}

// `n` returns on the box's rear face (the side facing the sensor), labelled with its instance.
void add_face_points(PointCloud& cloud, std::vector<std::uint32_t>& labels, const data::GtBox& g, int n, std::uint16_t instance,
                     double in_front = 0) {
  for (int k = 0; k < n; ++k) {
    const double y = g.box.cy - 0.6 + 1.2 * (k % 10) / 9.0, z = g.box.cz - 0.5 + 1.0 * (k / 10) / 9.0;
    const double x = g.box.cx - 0.5 * g.box.l + 0.01 - in_front;
    // Scale along the ray for an occluder: it sits on the line of sight in front of the face.
    const double f = in_front > 0 ? x / (g.box.cx - 0.5 * g.box.l + 0.01) : 1.0;
    cloud.push_back(static_cast<float>(x), static_cast<float>(y * f), static_cast<float>(z * f), 0.5F);
    labels.push_back(data::make_label(in_front > 0 ? semantic::building : semantic::car, instance));
  }
}

TEST(KittiExport, VirtualCameraAndTypes) {
  const data::KittiCalib c = virtual_kitti_calib();
  const Eigen::Vector3d ahead = c.lidar_to_rect(Eigen::Vector3d(10, 0, 0));
  EXPECT_NEAR(ahead.z(), 9.73, 1e-12);  // the camera is 0.27 m ahead
  EXPECT_NEAR(ahead.y(), -0.08, 1e-12);  // ... and 0.08 m lower: a point level with the LiDAR is above it
  EXPECT_NEAR(ahead.x(), 0.0, 1e-12);
  const auto uv = c.project(Eigen::Vector3d(0, 0, 10));
  ASSERT_TRUE(uv.has_value());
  EXPECT_NEAR(uv->x(), 610 + 45.0 / 10, 1e-9);  // principal point plus camera 2's offset
  EXPECT_NEAR(uv->y(), 175, 1e-9);
  data::GtBox g;
  for (const auto& [label, type] : std::vector<std::pair<int, std::string>>{{semantic::car, "Car"},
                                                                          {semantic::moving_car, "Car"},
                                                                          {semantic::truck, "Truck"},
                                                                          {semantic::bus, "Truck"},
                                                                          {semantic::person, "Pedestrian"},
                                                                          {semantic::moving_bicyclist, "Cyclist"},
                                                                          {semantic::bicycle, "Misc"},
                                                                          {semantic::pole, ""},
                                                                          {semantic::building, ""}}) {
    g.label = label;
    EXPECT_EQ(kitti_type_of(g), type) << label;
  }
}

TEST(KittiExport, LabelsTruncationOcclusionAndDontCare) {
  const data::KittiCalib calib = virtual_kitti_calib();
  PointCloud cloud;
  std::vector<std::uint32_t> labels;
  // 1: a car 15 m ahead with 100 own returns: visible, in the image.
  const data::GtBox visible = car_box(15, 0, 1, 100);
  add_face_points(cloud, labels, visible, 100, 1);
  // 2: a car 20 m ahead, half its rays stopped by a wall 2 m in front of it: partly occluded.
  const data::GtBox hidden = car_box(20, 6, 2, 50);
  add_face_points(cloud, labels, hidden, 50, 2);
  add_face_points(cloud, labels, hidden, 50, 0, 2.0);
  // 3: a car with 3 returns: DontCare. 4: one behind the sensor: not labelled. 5: a pole: not a KITTI class.
  const data::GtBox sparse = car_box(30, -3, 3, 3);
  add_face_points(cloud, labels, sparse, 3, 3);
  const data::GtBox behind = car_box(-15, 0, 4, 80);
  data::GtBox pole = car_box(12, 3, 5, 40);
  pole.label = semantic::pole;
  // 6: a car beside the car, 5 m ahead and 4 m to the left: cut by the image's left edge.
  const data::GtBox side = car_box(5, 4.5, 6, 60);
  add_face_points(cloud, labels, side, 60, 6);

  const auto objects = kitti_objects_for_frame(cloud, labels, {visible, hidden, sparse, behind, pole, side}, calib);
  ASSERT_EQ(objects.size(), 4u);
  EXPECT_EQ(objects[0].type, "Car");
  EXPECT_EQ(objects[0].occlusion, 0);
  EXPECT_EQ(objects[0].truncation, 0.0);
  EXPECT_GT(objects[0].bbox_height(), 40);
  const Box3D back = data::kitti_object_to_box(objects[0], calib);
  EXPECT_NEAR(box_iou_3d(back, visible.box), 1.0, 1e-9);
  EXPECT_NEAR(objects[0].alpha, wrap_angle(objects[0].rotation_y - std::atan2(objects[0].x, objects[0].z)), 1e-12);
  EXPECT_EQ(objects[1].type, "Car");
  EXPECT_EQ(objects[1].occlusion, 1);  // 50 of 100 rays blocked: between 0.2 and 0.6
  EXPECT_EQ(objects[2].type, "DontCare");
  EXPECT_EQ(objects[2].h, -1.0);
  EXPECT_GT(objects[2].bbox[2], objects[2].bbox[0]);
  EXPECT_EQ(objects[3].type, "Car");
  EXPECT_GT(objects[3].truncation, 0.05);
  EXPECT_LT(objects[3].truncation, 1.0);
  EXPECT_EQ(objects[3].bbox[0], 0.0);

  // Bad input and parameters.
  test::expect_psa_error([&] { kitti_objects_for_frame(cloud, {}, {visible}, calib); }, {"labels has 0 entries", "points"});
  KittiExportParams p;
  p.largely_occluded = 0.1;
  EXPECT_THROW(kitti_objects_for_frame(cloud, labels, {visible}, calib, p), UsageError);
  p = {};
  p.image_width = 0;
  EXPECT_THROW(p.validate(), UsageError);
  EXPECT_TRUE(kitti_objects_for_frame({}, {}, {}, calib).empty());
}

TEST(KittiExport, SynthWritesTheKittiLayout) {
  test::TempDir tmp;
  const auto run = [&](const fs::path& out, const std::string& jobs) {
    return test::run_command(test::tool("psa-synth") + " -q --kitti --sequences 2 --first-sequence 3 --frames 2 --seed 4 -j " + jobs +
                             " --out " + out.string());
  };
  auto r = run(tmp / "a", "1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_EQ(run(tmp / "b", "2").exit_code, 0);
  const fs::path training = tmp / "a" / "kitti" / "training";
  // Ids: sequence x frames + frame; frames.txt maps them back.
  EXPECT_EQ(read_file(training / "frames.txt"), "000006 03/000000\n000007 03/000001\n000008 04/000000\n000009 04/000001\n");
  EXPECT_EQ(read_file(tmp / "a" / "kitti" / "ImageSets" / "train.txt"), "000006\n000007\n000008\n000009\n");
  std::size_t cars = 0, dont_care = 0;
  for (const std::string id : {"000006", "000007", "000008", "000009"}) {
    for (const char* sub : {"label_2/", "calib/", "velodyne/"}) {
      const std::string name = std::string(sub) + id + (std::string(sub) == "velodyne/" ? ".bin" : ".txt");
      EXPECT_EQ(read_file(training / name), read_file(tmp / "b" / "kitti" / "training" / name)) << name;  // any -j
    }
    // The scan is the sequence frame's; every labelled box converts back to a GT box of that frame.
    const std::string seq = id == "000006" || id == "000007" ? "03" : "04", frame = id == "000006" || id == "000008" ? "000000" : "000001";
    EXPECT_EQ(read_file(training / "velodyne" / (id + ".bin")), read_file(tmp / "a" / "sequences" / seq / "velodyne" / (frame + ".bin")));
    const auto gt = data::read_boxes_json(tmp / "a" / "sequences" / seq / "boxes" / (frame + ".json"));
    data::FrameRef ref;
    ref.points = training / "velodyne" / (id + ".bin");
    const auto source = data::find_gt_boxes(ref);
    ASSERT_TRUE(source.has_value());
    EXPECT_EQ(source->kind, data::GtBoxSource::Kind::kitti_label);
    for (const auto& b : data::read_gt_boxes(*source)) {
      double best = 0;
      for (const auto& g : gt) best = std::max(best, box_iou_3d(b.box, g.box));
      EXPECT_GT(best, 1 - 1e-9) << id << " " << b.name;
      cars += b.name == "Car" ? 1 : 0;
    }
    for (const auto& o : data::read_kitti_label(training / "label_2" / (id + ".txt"))) {
      dont_care += o.type == "DontCare" ? 1 : 0;
      EXPECT_GE(o.occlusion, -1);
      EXPECT_LE(o.occlusion, 2);
      EXPECT_LE(o.truncation, 1.0);
    }
  }
  EXPECT_GT(cars, 8u);
  EXPECT_GT(dont_care, 0u);
  // The kitti.* keys are checked like every other key.
  r = test::run_command(test::tool("psa-synth") + " -q --kitti --frames 1 --sequences 1 --set kitti.min_pointz=3 --out " + (tmp / "c").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("kitti.min_points"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace psa::synth
