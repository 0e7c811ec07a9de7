#include "psa/data/gt_boxes.hpp"

#include <iterator>
#include <string>
#include <system_error>

#include "psa/common/error.hpp"

namespace psa::data {

namespace fs = std::filesystem;

std::optional<GtBoxSource> find_gt_boxes(const FrameRef& frame) {
  const fs::path& p = frame.points;
  std::error_code ec;
  if (p.parent_path().filename() == "velodyne") {
    const fs::path split = p.parent_path().parent_path();
    const fs::path json = split / "boxes" / fs::path(p.filename()).replace_extension(".json");
    if (fs::exists(json, ec)) return GtBoxSource{GtBoxSource::Kind::boxes_json, json, {}};
    const fs::path label = split / "label_2" / fs::path(p.filename()).replace_extension(".txt");
    if (fs::exists(label, ec)) {
      const fs::path calib = split / "calib" / fs::path(p.filename()).replace_extension(".txt");
      if (!fs::exists(calib, ec))
        throw Error("KITTI label " + label.string() + " has no calibration " + calib.string() + " to place its boxes in the LiDAR frame",
                    {label.string(), frame.id});
      return GtBoxSource{GtBoxSource::Kind::kitti_label, label, calib};
    }
  }
  std::string name = p.filename().string();
  for (const std::string ext : {".pcd.bin", ".bin", ".npy", ".pcd", ".ply"}) {
    if (name.size() > ext.size() && name.compare(name.size() - ext.size(), ext.size(), ext) == 0) {
      name.resize(name.size() - ext.size());
      break;
    }
  }
  const fs::path beside = p.parent_path() / (name + ".boxes.json");
  if (fs::exists(beside, ec)) return GtBoxSource{GtBoxSource::Kind::boxes_json, beside, {}};
  return std::nullopt;
}

std::vector<GtBox> read_gt_boxes(const GtBoxSource& source) {
  if (source.kind == GtBoxSource::Kind::boxes_json) return read_boxes_json(source.file);
  return kitti_objects_to_gt_boxes(read_kitti_label(source.file), read_kitti_calib(source.calib));
}

std::vector<GtBox> kitti_objects_to_gt_boxes(const std::vector<KittiObject>& objects, const KittiCalib& calib) {
  std::vector<GtBox> out;
  for (const KittiObject& o : objects) {
    if (o.type == "DontCare") continue;
    GtBox g;
    g.box = kitti_object_to_box(o, calib);
    g.name = o.type;
    g.label = -1;
    for (std::size_t k = 0; k < std::size(kKittiTypes); ++k)
      if (o.type == kKittiTypes[k]) g.label = static_cast<int>(k);
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace psa::data
