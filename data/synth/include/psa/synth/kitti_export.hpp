#pragma once
// A synthetic frame in the KITTI 3D object layout, so one evaluator (psa-eval --task detection) and one detector
// serve real and synthetic data:
//   <out>/kitti/training/velodyne/NNNNNN.bin, label_2/NNNNNN.txt, calib/NNNNNN.txt, and frames.txt (id -> XX/NNNNNN)
// seen by a virtual forward camera with a fixed calibration. Objects whose 3-D box projects into the image are
// labelled (Car, Truck, Pedestrian, Cyclist, Misc); those with fewer than min_points LiDAR points become DontCare
// regions, as KITTI's annotators left out objects they could not place in the scan.
// Truncation is the share of the projected box outside the image. Occlusion comes from the render: of the LiDAR
// rays that pass through the object's box, the share that stopped at something in front of it.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "psa/common/point_cloud.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/kitti_object.hpp"

namespace psa::synth {

struct KittiExportParams {
  double image_width = 1242;      // px, KITTI's usual image size
  double image_height = 375;      // px
  int min_points = 5;             // LiDAR points an object needs to be labelled; fewer: DontCare
  double partly_occluded = 0.2;   // occluded share of the object's rays from which occlusion is 1 (partly)
  double largely_occluded = 0.6;  // ... and from which it is 2 (largely)
  double max_depth = 80;          // m: objects farther along the camera axis are not labelled (KITTI labels to ~70-80 m)

  void validate() const;  // psa::UsageError naming the field
};

// The virtual camera: KITTI-like intrinsics (720 px focal length, principal point (610, 175), the colour cameras'
// baselines), no rectifying rotation, and a camera 0.27 m ahead of and 0.08 m below the LiDAR, looking along +x.
data::KittiCalib virtual_kitti_calib();

// KITTI type of a psa-synth GT box (by its raw SemanticKITTI label, moving variants included): car -> Car,
// truck and bus -> Truck (KITTI has no bus class; a Car detection on one stays a false positive), person ->
// Pedestrian, bicyclist -> Cyclist, parked bicycle -> Misc; "" for classes KITTI does not label.
std::string kitti_type_of(const data::GtBox& box);

// The label_2 objects of one rendered frame. `labels` are the frame's per-point SemanticKITTI labels (semantic |
// instance << 16), matched to the boxes by instance id.
std::vector<data::KittiObject> kitti_objects_for_frame(const PointCloud& cloud, const std::vector<std::uint32_t>& labels,
                                                       const std::vector<data::GtBox>& boxes, const data::KittiCalib& calib,
                                                       const KittiExportParams& params = {});

}  // namespace psa::synth
