#pragma once
// Where a frame's ground-truth boxes live, and reading them as LiDAR-frame GtBox lists whatever the layout:
//   <root>/sequences/XX/boxes/NNNNNN.json   beside velodyne/ (psa-synth; boxes_json.hpp)
//   <dir>/<name>.boxes.json                 beside a single point file (../shared/data/real)
//   <split>/label_2/NNNNNN.txt + calib/NNNNNN.txt beside velodyne/ (the KITTI object layout; kitti_object.hpp)
#include <filesystem>
#include <optional>
#include <vector>

#include "psa/data/boxes_json.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/kitti_object.hpp"

namespace psa::data {

struct GtBoxSource {
  enum class Kind { boxes_json, kitti_label };
  Kind kind = Kind::boxes_json;
  std::filesystem::path file;   // the boxes JSON or the label_2 file
  std::filesystem::path calib;  // the KITTI calib file (kitti_label only)
};

// The first existing source in the order above; nullopt when the frame has none. A label_2 file without its calib
// is an error naming both (a KITTI label cannot be placed in the LiDAR frame without it).
std::optional<GtBoxSource> find_gt_boxes(const FrameRef& frame);

// Reads a source. KITTI objects become LiDAR-frame boxes (kitti_objects_to_gt_boxes).
std::vector<GtBox> read_gt_boxes(const GtBoxSource& source);

// KITTI objects as LiDAR-frame GtBox: name = the KITTI type, label = its index in kKittiTypes (-1 for another
// type), no instance or point count; DontCare regions are image-only and left out.
std::vector<GtBox> kitti_objects_to_gt_boxes(const std::vector<KittiObject>& objects, const KittiCalib& calib);

// KITTI's object types, in the order of their label index.
inline constexpr const char* kKittiTypes[] = {"Car", "Van", "Truck", "Pedestrian", "Person_sitting", "Cyclist", "Tram", "Misc"};

}  // namespace psa::data
