#pragma once
// The KITTI 3D object layout: label_2/NNNNNN.txt (one object per line, camera 2's rectified frame) and
// calib/NNNNNN.txt (projection matrices P0..P3, R0_rect, Tr_velo_to_cam), converted to and from LiDAR-frame
// upright boxes (Box3D).
//
// label_2 line: type truncated occluded alpha left top right bottom h w l x y z rotation_y [score]
//   x, y, z is the bottom centre of the box in the rectified camera frame (x right, y down, z forward), h w l its
//   height, width and length in metres, rotation_y its yaw about the camera's y axis (0 = facing camera +x).
// Box conversion follows the convention every KITTI toolkit uses (OpenPCDet's box3d_lidar_to_kitti_camera):
//   bottom centre_rect = R0_rect * Tr_velo_to_cam * (cx, cy, cz - h/2, 1), rotation_y = -yaw - pi/2,
// and exactly its inverse back. The yaw mapping treats the camera's -y axis as the LiDAR's +z; KITTI's rigs are
// level to within ~0.5 degrees, and using the same mapping as published detectors keeps our predictions and GT
// comparable with theirs.
#include <Eigen/Core>

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "psa/common/box3d.hpp"

namespace psa::data {

struct KittiObject {
  std::string type;                  // Car, Van, Truck, Pedestrian, Person_sitting, Cyclist, Tram, Misc, DontCare
  double truncation = 0;             // share of the object outside the image, 0..1 (-1 for DontCare)
  int occlusion = 0;                 // 0 fully visible, 1 partly, 2 largely occluded, 3 unknown (-1 for DontCare)
  double alpha = 0;                  // observation angle, radians, [-pi, pi] (-10 for DontCare)
  std::array<double, 4> bbox{};      // 2-D box in image 2: left, top, right, bottom, pixels
  double h = 0, w = 0, l = 0;        // 3-D size, metres
  double x = 0, y = 0, z = 0;        // bottom centre in the rectified camera frame, metres
  double rotation_y = 0;             // yaw about the camera's y axis, radians, [-pi, pi]
  std::optional<double> score;       // detection confidence; only in prediction files (the 16th field)

  double bbox_height() const { return bbox[3] - bbox[1]; }  // the devkit's difficulty measure, pixels
};

// Parses a label_2 text: 15 fields per line (16 with a score), blank lines ignored. `source` names the file in
// errors, which also give the line number: a wrong field count, a field that is not a number, a non-finite
// value, a negative size (other than DontCare's -1), an occlusion outside -1..3.
std::vector<KittiObject> parse_kitti_label(std::string_view text, const std::string& source = "");
std::vector<KittiObject> read_kitti_label(const std::filesystem::path& path);
// One line per object in the field order above; numbers in shortest round-trip form (parse gives them back
// exactly); the score only where present.
std::string kitti_label_to_text(const std::vector<KittiObject>& objects);
void write_kitti_label(const std::filesystem::path& path, const std::vector<KittiObject>& objects);  // atomic

struct KittiCalib {
  using Matrix34 = Eigen::Matrix<double, 3, 4>;
  std::array<Matrix34, 4> P = {Matrix34::Zero(), Matrix34::Zero(), Matrix34::Zero(), Matrix34::Zero()};  // P0..P3: rectified frame -> pixels
  Eigen::Matrix3d R0_rect = Eigen::Matrix3d::Identity();                // rectifying rotation of camera 0
  Matrix34 Tr_velo_to_cam = Matrix34::Zero();                          // LiDAR frame -> camera 0 frame

  Eigen::Vector3d lidar_to_rect(const Eigen::Vector3d& p) const;  // R0_rect * Tr_velo_to_cam * [p; 1]
  Eigen::Vector3d rect_to_lidar(const Eigen::Vector3d& p) const;  // the exact inverse
  // Pixel of a rectified-frame point in camera `camera` (2 = the left colour camera of label_2); nullopt for a
  // point at or behind the camera plane.
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& rect, int camera = 2) const;
};

// Parses a calib text ("KEY: v1 v2 ..." per line). P0..P3 need 12 numbers, R0_rect 9, Tr_velo_to_cam 12; the
// KITTI tracking names R_rect and Tr_velo_cam are accepted too, other keys (Tr_imu_to_velo) ignored. Missing or
// short entries are errors naming the key and the file.
KittiCalib parse_kitti_calib(std::string_view text, const std::string& source = "");
KittiCalib read_kitti_calib(const std::filesystem::path& path);
std::string kitti_calib_to_text(const KittiCalib& calib);  // P0..P3, R0_rect, Tr_velo_to_cam; round-trips exactly

// LiDAR-frame upright box -> label_2 geometry (x y z h w l rotation_y; the other fields left as they are in
// `base`) and back. rotation_y and yaw are wrapped to [-pi, pi).
KittiObject box_to_kitti_object(const Box3D& box, const KittiCalib& calib, KittiObject base = {});
Box3D kitti_object_to_box(const KittiObject& object, const KittiCalib& calib);

// The eight corners of an object's box in the rectified camera frame: the four bottom corners (y = object y)
// then the four top ones.
std::array<Eigen::Vector3d, 8> kitti_object_corners(const KittiObject& object);

// Image-2 extent of an object, unclipped: its 3-D box cut at the plane `near` metres in front of the camera and
// projected (left, top, right, bottom may lie outside the image); nullopt when nothing lies in front of the camera.
std::optional<std::array<double, 4>> project_to_image_extent(const KittiObject& object, const KittiCalib& calib, double near = 0.1);

// Image-2 box of an object: project_to_image_extent clipped to a width x height image (KITTI's images are about 1242 x 375; the calib does not say). nullopt when
// nothing of the box lies in front of the camera or inside the image.
std::optional<std::array<double, 4>> project_to_image_box(const KittiObject& object, const KittiCalib& calib, double width = 1242,
                                                          double height = 375, double near = 0.1);

}  // namespace psa::data
