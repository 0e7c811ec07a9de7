// The KITTI object layout: label_2 and calib parsing (every bad-input error with file and line), writing that
// round-trips exactly, the LiDAR <-> rectified-camera box conversion, corners and the projected image box, and the
// two real training frames: their boxes, converted to the LiDAR frame, hold the objects' points.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "data_test_helpers.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/kitti_object.hpp"
#include "test_support.hpp"

namespace psa::data {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A KITTI-like calibration (made up: rounded intrinsics, rotations of about 0.5 degrees, KITTI-sized offsets), so
// the unit tests need no shared data; the real files are read from ../shared only.
const char* kCalib =
    "P0: 7.200000000e+02 0.000000000e+00 6.100000000e+02 0.000000000e+00 0.000000000e+00 7.200000000e+02 1.750000000e+02 "
    "0.000000000e+00 0.000000000e+00 0.000000000e+00 1.000000000e+00 0.000000000e+00\n"
    "P1: 7.200000000e+02 0.000000000e+00 6.100000000e+02 -3.850000000e+02 0.000000000e+00 7.200000000e+02 1.750000000e+02 "
    "0.000000000e+00 0.000000000e+00 0.000000000e+00 1.000000000e+00 0.000000000e+00\n"
    "P2: 7.200000000e+02 0.000000000e+00 6.100000000e+02 4.500000000e+01 0.000000000e+00 7.200000000e+02 1.750000000e+02 "
    "-3.000000000e-01 0.000000000e+00 0.000000000e+00 1.000000000e+00 5.000000000e-03\n"
    "P3: 7.200000000e+02 0.000000000e+00 6.100000000e+02 -3.400000000e+02 0.000000000e+00 7.200000000e+02 1.750000000e+02 "
    "2.300000000e+00 0.000000000e+00 0.000000000e+00 1.000000000e+00 3.000000000e-03\n"
    "R0_rect: 9.999317465e-01 -9.133200414e-03 -7.286084276e-03 9.113223775e-03 9.999546364e-01 -2.770258026e-03 "
    "7.311055075e-03 2.703669230e-03 9.999696189e-01\n"
    "Tr_velo_to_cam: -7.074596178e-04 -9.999935504e-01 3.521174080e-03 -3.000000000e-02 1.759656808e-03 -3.522414388e-03 "
    "-9.999922481e-01 -7.000000000e-02 9.999982016e-01 -7.012580757e-04 1.762137425e-03 -3.000000000e-01\n"
    "Tr_imu_to_velo: 1 0 0 -0.8 0 1 0 0.3 0 0 1 -0.8\n"
    "calib_time: 09-Jan-2012 13:57:47\n";

const char* kPedestrian = "Pedestrian 0.00 0 -0.35 690.50 150.25 780.00 300.75 1.75 0.55 0.90 1.20 1.55 9.30 -0.12\n";

TEST(KittiLabel, ParsesEveryField) {
  const auto objects = parse_kitti_label(std::string(kPedestrian) + "\nDontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10\n"
                                         "Car 0.5 2 1.5 1 2 3 4 1.5 1.6 3.9 -2 1.7 20 -1.5 0.875\n");
  ASSERT_EQ(objects.size(), 3u);
  const KittiObject& p = objects[0];
  EXPECT_EQ(p.type, "Pedestrian");
  EXPECT_EQ(p.truncation, 0.0);
  EXPECT_EQ(p.occlusion, 0);
  EXPECT_DOUBLE_EQ(p.alpha, -0.35);
  EXPECT_DOUBLE_EQ(p.bbox[0], 690.50);
  EXPECT_DOUBLE_EQ(p.bbox[3], 300.75);
  EXPECT_NEAR(p.bbox_height(), 150.5, 1e-9);
  EXPECT_DOUBLE_EQ(p.h, 1.75);
  EXPECT_DOUBLE_EQ(p.w, 0.55);
  EXPECT_DOUBLE_EQ(p.l, 0.90);
  EXPECT_DOUBLE_EQ(p.x, 1.20);
  EXPECT_DOUBLE_EQ(p.y, 1.55);
  EXPECT_DOUBLE_EQ(p.z, 9.30);
  EXPECT_DOUBLE_EQ(p.rotation_y, -0.12);
  EXPECT_FALSE(p.score.has_value());
  EXPECT_EQ(objects[1].type, "DontCare");
  EXPECT_EQ(objects[1].occlusion, -1);
  EXPECT_EQ(objects[1].h, -1.0);
  ASSERT_TRUE(objects[2].score.has_value());
  EXPECT_EQ(*objects[2].score, 0.875);
  EXPECT_EQ(objects[2].occlusion, 2);
  EXPECT_TRUE(parse_kitti_label("").empty());
  EXPECT_TRUE(parse_kitti_label("\n  \n").empty());
  // Windows line ends and tabs.
  EXPECT_EQ(parse_kitti_label("Car\t0 0 0 1 2 3 4 1 1 1 0 0 5 0\r\n").size(), 1u);
}

TEST(KittiLabel, WriteRoundTripsExactly) {
  auto objects = parse_kitti_label(std::string(kPedestrian) + "Car 0.5 2 1.5 1 2 3 4 1.5 1.6 3.9 -2 1.7 20 -1.5 0.875\n");
  objects[0].x = 1.0 / 3.0;  // not representable in 2 decimals
  objects[1].score = 0.1234567890123;
  const std::string text = kitti_label_to_text(objects);
  const auto again = parse_kitti_label(text);
  ASSERT_EQ(again.size(), 2u);
  EXPECT_EQ(again[0].x, 1.0 / 3.0);
  EXPECT_FALSE(again[0].score.has_value());
  EXPECT_EQ(*again[1].score, 0.1234567890123);
  EXPECT_EQ(kitti_label_to_text(again), text);
  test::TempDir tmp;
  write_kitti_label(tmp / "label_2" / "000000.txt", objects);
  EXPECT_EQ(kitti_label_to_text(read_kitti_label(tmp / "label_2" / "000000.txt")), text);
}

TEST(KittiLabel, BadLinesNameTheFileAndLine) {
  test::expect_psa_error([] { parse_kitti_label("Car 0 0 0 1 2 3 4 1 1 1 0 0 5 0\nCar 0 0 0 1 2 3 4 1 1 1 0 0 5\n", "l.txt"); },
                         {"l.txt", "line 2", "14 fields", "expected 15"});
  test::expect_psa_error([] { parse_kitti_label("Car 0 0 0 1 2 3 4 1 1 1 0 0 5 0 0.5 7\n", "l.txt"); }, {"line 1", "17 fields"});
  test::expect_psa_error([] { parse_kitti_label("Car 0 0 0 1 2 3 4 abc 1 1 0 0 5 0\n", "l.txt"); }, {"line 1", "field 9 (h)", "'abc'"});
  test::expect_psa_error([] { parse_kitti_label("Car 0 0 0 1 2 3 4 1 1 1 0 0 nan 0\n", "l.txt"); }, {"field 14 (z)", "not finite"});
  test::expect_psa_error([] { parse_kitti_label("Car 0 0 0 1 2 3 4 1 1 1 0 0 inf 0\n", "l.txt"); }, {"field 14 (z)", "not finite"});
  test::expect_psa_error([] { parse_kitti_label("Car 0 1.5 0 1 2 3 4 1 1 1 0 0 5 0\n", "l.txt"); }, {"occluded is 1.5"});
  test::expect_psa_error([] { parse_kitti_label("Car 0 4 0 1 2 3 4 1 1 1 0 0 5 0\n", "l.txt"); }, {"occluded is 4"});
  test::expect_psa_error([] { parse_kitti_label("Car 0 0 0 1 2 3 4 1 -1 1 0 0 5 0\n", "l.txt"); }, {"w is -1", ">= 0"});
  test::expect_psa_error([] { read_kitti_label("/nonexistent/label_2/000000.txt"); }, {"/nonexistent/label_2/000000.txt"});
}

TEST(KittiCalib, ParsesAndRoundTrips) {
  const KittiCalib c = parse_kitti_calib(kCalib);
  EXPECT_DOUBLE_EQ(c.P[2](0, 0), 720.0);
  EXPECT_DOUBLE_EQ(c.P[2](0, 3), 45.0);
  EXPECT_DOUBLE_EQ(c.P[2](2, 3), 5e-03);
  EXPECT_DOUBLE_EQ(c.R0_rect(0, 1), -9.133200414e-03);
  EXPECT_DOUBLE_EQ(c.Tr_velo_to_cam(2, 3), -0.3);
  const KittiCalib again = parse_kitti_calib(kitti_calib_to_text(c));
  for (int i = 0; i < 4; ++i) EXPECT_EQ(again.P[static_cast<std::size_t>(i)], c.P[static_cast<std::size_t>(i)]);
  EXPECT_EQ(again.R0_rect, c.R0_rect);
  EXPECT_EQ(again.Tr_velo_to_cam, c.Tr_velo_to_cam);
  // KITTI tracking's key names.
  std::string tracking = kitti_calib_to_text(c);
  tracking.replace(tracking.find("R0_rect"), 7, "R_rect");
  tracking.replace(tracking.find("Tr_velo_to_cam"), 14, "Tr_velo_cam");
  EXPECT_EQ(parse_kitti_calib(tracking).Tr_velo_to_cam, c.Tr_velo_to_cam);
  // A point through the calibration and back.
  const Eigen::Vector3d p(12.5, -3.25, -1.0);
  EXPECT_LT((c.rect_to_lidar(c.lidar_to_rect(p)) - p).norm(), 1e-12);
  // A LiDAR point straight ahead lands near the image centre column of camera 2, in front of it.
  const auto uv = c.project(c.lidar_to_rect(Eigen::Vector3d(20, 0, 0)));
  ASSERT_TRUE(uv.has_value());
  EXPECT_NEAR(uv->x(), 610, 15);
  EXPECT_FALSE(c.project(c.lidar_to_rect(Eigen::Vector3d(-20, 0, 0))).has_value());  // behind the camera
  EXPECT_THROW(c.project(Eigen::Vector3d(0, 0, 5), 4), UsageError);
}

TEST(KittiCalib, BadCalibsNameTheKeyAndFile) {
  std::string text = kCalib;
  const auto without = [&](const std::string& key) {
    std::string t = text;
    const std::size_t at = t.find(key + ":");
    t.erase(at, t.find('\n', at) - at + 1);
    return t;
  };
  test::expect_psa_error([&] { parse_kitti_calib(without("Tr_velo_to_cam"), "calib/000000.txt"); },
                         {"calib/000000.txt", "no Tr_velo_to_cam", "keys: P0, P1, P2, P3, R0_rect, Tr_imu_to_velo, calib_time"});
  test::expect_psa_error([&] { parse_kitti_calib(without("P2"), "c.txt"); }, {"no P2"});
  std::string short_r0 = text;
  short_r0.replace(short_r0.find(" 9.999696189e-01\n"), 16, "");
  test::expect_psa_error([&] { parse_kitti_calib(short_r0, "c.txt"); }, {"R0_rect (line 5) has 8 numbers, expected 9"});
  std::string bad_number = text;
  bad_number.replace(bad_number.find("7.200000000e+02"), 15, "x.200000000e+02");
  test::expect_psa_error([&] { parse_kitti_calib(bad_number, "c.txt"); }, {"P0 (line 1)", "not a finite number"});
  std::string singular = text;
  singular.replace(singular.find("R0_rect: 9.999317465e-01"), 24, "R0_rect: 0");
  EXPECT_NO_THROW(parse_kitti_calib(singular));  // still invertible with one entry changed
  test::expect_psa_error([] { parse_kitti_calib("P0: 0 0 0 0 0 0 0 0 0 0 0 0\nP1: 0 0 0 0 0 0 0 0 0 0 0 0\nP2: 0 0 0 0 0 0 0 0 0 0 0 0\n"
                                                "P3: 0 0 0 0 0 0 0 0 0 0 0 0\nR0_rect: 0 0 0 0 0 0 0 0 0\nTr_velo_to_cam: 0 0 0 0 0 0 0 0 0 0 0 0\n", "z.txt"); },
                         {"z.txt", "R0_rect is singular"});
  test::expect_psa_error([] { parse_kitti_calib("", "empty.txt"); }, {"empty.txt", "no P0", "keys: none"});
}

TEST(KittiBoxes, LidarCameraRoundTripIsExact) {
  const KittiCalib c = parse_kitti_calib(kCalib);
  for (double yaw : {-3.1, -kPi / 2, -0.3, 0.0, 0.7, kPi / 2, 3.0}) {
    Box3D b;
    b.cx = 15.3;
    b.cy = -4.2;
    b.cz = -0.8;
    b.l = 4.1;
    b.w = 1.7;
    b.h = 1.55;
    b.yaw = yaw;
    const KittiObject o = box_to_kitti_object(b, c);
    EXPECT_GE(o.rotation_y, -kPi);
    EXPECT_LT(o.rotation_y, kPi);
    const Box3D back = kitti_object_to_box(o, c);
    EXPECT_NEAR(back.cx, b.cx, 1e-6);
    EXPECT_NEAR(back.cy, b.cy, 1e-6);
    EXPECT_NEAR(back.cz, b.cz, 1e-6);
    EXPECT_EQ(back.l, b.l);
    EXPECT_EQ(back.w, b.w);
    EXPECT_EQ(back.h, b.h);
    EXPECT_NEAR(std::abs(wrap_angle(back.yaw - b.yaw)), 0.0, 1e-9) << yaw;
    // Camera -> LiDAR -> camera too.
    const KittiObject twice = box_to_kitti_object(back, c);
    EXPECT_NEAR(twice.x, o.x, 1e-6);
    EXPECT_NEAR(twice.y, o.y, 1e-6);
    EXPECT_NEAR(twice.z, o.z, 1e-6);
    EXPECT_NEAR(std::abs(wrap_angle(twice.rotation_y - o.rotation_y)), 0.0, 1e-9);
  }
  // The conventions: a box ahead of the car (LiDAR +x) is ahead of the camera (+z), its bottom below the camera
  // (+y down); heading LiDAR +x (yaw 0) is rotation_y -pi/2, heading the camera's +x (LiDAR -y) is rotation_y 0.
  Box3D ahead;
  ahead.cx = 20;
  ahead.cz = -0.9;
  ahead.l = 4;
  ahead.w = 1.8;
  ahead.h = 1.5;
  const KittiObject o = box_to_kitti_object(ahead, c);
  EXPECT_NEAR(o.z, 20 - 0.27, 0.1);
  // The bottom is 1.65 m below the LiDAR; camera 0 sits 0.07 m lower and the rig is tilted by about 0.5 degrees.
  EXPECT_NEAR(o.y, 1.560, 0.005);
  EXPECT_NEAR(o.rotation_y, -kPi / 2, 1e-12);
  ahead.yaw = -kPi / 2;
  EXPECT_NEAR(box_to_kitti_object(ahead, c).rotation_y, 0.0, 1e-12);
  // The other fields of the base object are kept.
  KittiObject base;
  base.type = "Car";
  base.score = 0.5;
  const KittiObject with_base = box_to_kitti_object(ahead, c, base);
  EXPECT_EQ(with_base.type, "Car");
  EXPECT_EQ(*with_base.score, 0.5);
}

TEST(KittiBoxes, CornersAndImageBox) {
  KittiObject o;
  o.x = 1;
  o.y = 2;
  o.z = 10;
  o.h = 1.5;
  o.w = 2;
  o.l = 4;
  o.rotation_y = 0;
  const auto corners = kitti_object_corners(o);
  EXPECT_EQ(corners[0], Eigen::Vector3d(3, 2, 11));     // +l/2 along camera x, +w/2 along z, on the bottom
  EXPECT_EQ(corners[6], Eigen::Vector3d(-1, 0.5, 9));   // the opposite top corner
  o.rotation_y = kPi / 2;                                // heading now -z (towards the camera)
  EXPECT_LT((kitti_object_corners(o)[0] - Eigen::Vector3d(2, 2, 8)).norm(), 1e-12);
  o.rotation_y = 0;

  const KittiCalib c = parse_kitti_calib(kCalib);
  // Fully in view: the box is the corners' projected extent.
  const auto box = project_to_image_box(o, c);
  ASSERT_TRUE(box.has_value());
  double left = 1e9, right = -1e9, top = 1e9, bottom = -1e9;
  for (const auto& p : corners) {
    const auto uv = *c.project(p);
    left = std::min(left, uv.x());
    right = std::max(right, uv.x());
    top = std::min(top, uv.y());
    bottom = std::max(bottom, uv.y());
  }
  EXPECT_NEAR((*box)[0], left, 1e-9);
  EXPECT_NEAR((*box)[1], top, 1e-9);
  EXPECT_NEAR((*box)[2], right, 1e-9);
  EXPECT_NEAR((*box)[3], bottom, 1e-9);
  // Partly outside the image: clipped to 0..width-1.
  KittiObject side = o;
  side.x = -9;
  const auto clipped = project_to_image_box(side, c);
  ASSERT_TRUE(clipped.has_value());
  EXPECT_EQ((*clipped)[0], 0.0);
  // Straddling the camera plane: cut at the near plane, still a box reaching the image border.
  KittiObject straddle = o;
  straddle.z = 0.5;
  straddle.x = 2;
  straddle.y = 0.75;  // spans the camera's height, so the cut box is in the image
  const auto near_box = project_to_image_box(straddle, c);
  ASSERT_TRUE(near_box.has_value());
  EXPECT_EQ((*near_box)[2], 1241.0);
  EXPECT_EQ((*near_box)[1], 0.0);
  EXPECT_EQ((*near_box)[3], 374.0);
  // Close and low, the same box lies wholly below the image.
  straddle.y = 2;
  EXPECT_FALSE(project_to_image_box(straddle, c).has_value());
  // Behind the camera, or wholly beside the image: none.
  KittiObject behind = o;
  behind.z = -10;
  EXPECT_FALSE(project_to_image_box(behind, c).has_value());
  KittiObject beside = o;
  beside.x = -200;
  EXPECT_FALSE(project_to_image_box(beside, c).has_value());
  EXPECT_THROW(project_to_image_box(o, c, 0, 375), UsageError);
}

// Points of a LiDAR cloud inside a box.
std::size_t points_inside(const PointCloud& cloud, const Box3D& box) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) n += box.contains(cloud.x[i], cloud.y[i], cloud.z[i]) ? 1 : 0;
  return n;
}

// The same count done the other way round: every point moved into the rectified camera frame and tested against
// the label's own box there (rotation about camera y, bottom at the label's y). Independent of the box conversion.
std::size_t points_inside_camera_box(const PointCloud& cloud, const KittiObject& o, const KittiCalib& calib) {
  const double c = std::cos(o.rotation_y), s = std::sin(o.rotation_y);
  std::size_t n = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = calib.lidar_to_rect(Eigen::Vector3d(cloud.x[i], cloud.y[i], cloud.z[i])) - Eigen::Vector3d(o.x, o.y, o.z);
    const double along = c * p.x() - s * p.z(), across = s * p.x() + c * p.z();  // the inverse of the corner rotation
    n += (std::abs(along) <= 0.5 * o.l && std::abs(across) <= 0.5 * o.w && p.y() <= 0 && p.y() >= -o.h) ? 1 : 0;
  }
  return n;
}

TEST(KittiRealFrames, LabelledBoxesHoldTheirObjectsPoints) {
  // Measured, and checked by eye in psa-view (PsaView.DrawsKittiLabelBoxesOfTheRealFrame draws the same view): the
  // pedestrian's blob at 9 m fills its box; at 46-69 m a few scan lines of the cyclist, car and truck lie in theirs. Each projected 3-D box overlaps the label's hand-drawn 2-D box.
  const std::map<std::string, std::vector<std::pair<std::string, std::size_t>>> expected = {
      {"000000", {{"Pedestrian", 377}}},
      {"000001", {{"Truck", 71}, {"Car", 9}, {"Cyclist", 18}}},
  };
  for (const auto& [frame, objects] : expected) {
    PSA_REQUIRE_REAL_FRAME(velodyne, "kitti_object/training/velodyne/" + frame + ".bin");
    PSA_REQUIRE_REAL_FRAME(label, "kitti_object/training/label_2/" + frame + ".txt");
    PSA_REQUIRE_REAL_FRAME(calib_file, "kitti_object/training/calib/" + frame + ".txt");
    const PointCloud cloud = read_kitti_bin(velodyne);
    const KittiCalib calib = read_kitti_calib(calib_file);
    std::vector<KittiObject> labelled;
    std::size_t dont_care = 0;
    for (const KittiObject& o : read_kitti_label(label)) {
      if (o.type == "DontCare") ++dont_care;
      else labelled.push_back(o);
    }
    EXPECT_EQ(dont_care, frame == "000001" ? 4u : 0u);
    ASSERT_EQ(labelled.size(), objects.size()) << frame;
    for (std::size_t k = 0; k < labelled.size(); ++k) {
      const KittiObject& o = labelled[k];
      EXPECT_EQ(o.type, objects[k].first) << frame;
      const Box3D box = kitti_object_to_box(o, calib);
      EXPECT_EQ(points_inside(cloud, box), objects[k].second) << frame << " " << o.type;
      // The camera-frame count differs only by points within the calibration's tilt of a face.
      const double camera_count = static_cast<double>(points_inside_camera_box(cloud, o, calib));
      EXPECT_NEAR(camera_count, static_cast<double>(objects[k].second), 0.05 * static_cast<double>(objects[k].second) + 2) << frame << " " << o.type;
      const auto image_box = project_to_image_box(o, calib);
      ASSERT_TRUE(image_box.has_value()) << frame << " " << o.type;
      // The hand-drawn box is tight around the visible object, the projected 3-D box a little larger (10 px on the
      // 8 m pedestrian, 1 px on the far objects).
      const auto& a = *image_box;
      const auto& b = o.bbox;
      const double overlap = std::max(0.0, std::min(a[2], b[2]) - std::max(a[0], b[0])) * std::max(0.0, std::min(a[3], b[3]) - std::max(a[1], b[1]));
      const double iou = overlap / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - overlap);
      std::printf("%s %s: %zu points, image box IoU with the label %.3f\n", frame.c_str(), o.type.c_str(), objects[k].second, iou);
      EXPECT_GT(iou, 0.85) << frame << " " << o.type;
    }
  }
}

}  // namespace
}  // namespace psa::data
