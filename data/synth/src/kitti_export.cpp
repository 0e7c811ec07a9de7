#include "psa/synth/kitti_export.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/synth/semantic_ids.hpp"

namespace psa::synth {
namespace {

// Entry distance of the ray from the sensor origin along unit `d` into the box, or +inf when it misses.
double ray_entry(const Box3D& b, double dx, double dy, double dz) {
  const double c = std::cos(b.yaw), s = std::sin(b.yaw);
  // Origin and direction in the box frame (rotation by -yaw about z).
  const double o[3] = {c * -b.cx + s * -b.cy, -s * -b.cx + c * -b.cy, -b.cz};
  const double d[3] = {c * dx + s * dy, -s * dx + c * dy, dz};
  const double half[3] = {0.5 * b.l, 0.5 * b.w, 0.5 * b.h};
  double enter = -std::numeric_limits<double>::infinity(), leave = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (std::abs(o[k]) > half[k]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double t0 = (-half[k] - o[k]) / d[k], t1 = (half[k] - o[k]) / d[k];
    if (t0 > t1) std::swap(t0, t1);
    enter = std::max(enter, t0);
    leave = std::min(leave, t1);
  }
  return enter <= leave && leave > 0 ? std::max(enter, 0.0) : std::numeric_limits<double>::infinity();
}

// Share of the rays through the box that stopped in front of it; -1 when no ray passed through it.
double occluded_share(const PointCloud& cloud, const std::vector<std::uint32_t>& labels, const data::GtBox& g) {
  const Box3D& b = g.box;
  const double radius = 0.5 * std::sqrt(b.l * b.l + b.w * b.w + b.h * b.h);
  std::size_t visible = 0, occluded = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (g.instance >= 0 && data::instance_of(labels[i]) == static_cast<std::uint16_t>(g.instance)) {
      ++visible;
      continue;
    }
    const double x = cloud.x[i], y = cloud.y[i], z = cloud.z[i];
    const double range = std::sqrt(x * x + y * y + z * z);
    if (!(range > 0)) continue;
    const double dx = x / range, dy = y / range, dz = z / range;
    // Cheap reject: the ray passes farther from the box centre than its half diagonal.
    const double along = b.cx * dx + b.cy * dy + b.cz * dz;
    const double ex = b.cx - along * dx, ey = b.cy - along * dy, ez = b.cz - along * dz;
    if (along <= 0 || ex * ex + ey * ey + ez * ez > radius * radius) continue;
    const double entry = ray_entry(b, dx, dy, dz);  // +inf: the ray misses the box
    if (std::isfinite(entry) && entry > range) ++occluded;
  }
  const std::size_t rays = visible + occluded;
  return rays == 0 ? -1.0 : static_cast<double>(occluded) / static_cast<double>(rays);
}

}  // namespace

void KittiExportParams::validate() const {
  if (!(image_width >= 2) || !(image_height >= 2))
    throw UsageError("KITTI export image size must be at least 2 x 2 px, got " + std::to_string(image_width) + " x " + std::to_string(image_height));
  if (min_points < 0) throw UsageError("KITTI export min_points must be >= 0, got " + std::to_string(min_points));
  if (!(partly_occluded >= 0 && partly_occluded <= largely_occluded && largely_occluded <= 1))
    throw UsageError("KITTI export occlusion levels must satisfy 0 <= partly (" + std::to_string(partly_occluded) + ") <= largely (" +
                     std::to_string(largely_occluded) + ") <= 1");
  if (!(max_depth > 0)) throw UsageError("KITTI export max_depth must be > 0, got " + std::to_string(max_depth));
}

data::KittiCalib virtual_kitti_calib() {
  data::KittiCalib c;
  const double baseline_x[4] = {0.0, -385.0, 45.0, -340.0};  // P[0][3]: focal length x the camera's offset from camera 0
  for (int k = 0; k < 4; ++k) c.P[static_cast<std::size_t>(k)] << 720, 0, 610, baseline_x[k], 0, 720, 175, 0, 0, 0, 1, 0;
  // Camera axes (x right, y down, z forward) from the LiDAR's (x forward, y left, z up); the camera sits 0.27 m ahead
  // of and 0.08 m below the LiDAR.
  c.Tr_velo_to_cam << 0, -1, 0, 0, 0, 0, -1, -0.08, 1, 0, 0, -0.27;
  return c;
}

std::string kitti_type_of(const data::GtBox& box) {
  namespace id = semantic;
  switch (static_cast<std::uint16_t>(box.label)) {
    case id::car:
    case id::moving_car: return "Car";
    case id::truck:
    case id::moving_truck:
    case id::bus:
    case id::moving_bus: return "Truck";
    case id::person:
    case id::moving_person: return "Pedestrian";
    case id::bicyclist:
    case id::moving_bicyclist: return "Cyclist";
    case id::bicycle: return "Misc";
    default: return "";
  }
}

std::vector<data::KittiObject> kitti_objects_for_frame(const PointCloud& cloud, const std::vector<std::uint32_t>& labels,
                                                       const std::vector<data::GtBox>& boxes, const data::KittiCalib& calib,
                                                       const KittiExportParams& params) {
  params.validate();
  if (labels.size() != cloud.size())
    throw Error("KITTI export: labels has " + std::to_string(labels.size()) + " entries, cloud has " + std::to_string(cloud.size()) + " points");
  std::vector<data::KittiObject> out;
  for (const data::GtBox& g : boxes) {
    const std::string type = kitti_type_of(g);
    if (type.empty()) continue;
    data::KittiObject o = data::box_to_kitti_object(g.box, calib);
    if (!(o.z > 0) || o.z > params.max_depth) continue;
    const auto extent = data::project_to_image_extent(o, calib);
    const auto clipped = data::project_to_image_box(o, calib, params.image_width, params.image_height);
    if (!extent || !clipped) continue;  // not in the image
    o.bbox = *clipped;
    const double full = ((*extent)[2] - (*extent)[0]) * ((*extent)[3] - (*extent)[1]);
    const double inside = ((*clipped)[2] - (*clipped)[0]) * ((*clipped)[3] - (*clipped)[1]);
    if (g.points >= 0 && g.points < params.min_points) {
      data::KittiObject dc;
      dc.type = "DontCare";
      dc.truncation = -1;
      dc.occlusion = -1;
      dc.alpha = -10;
      dc.bbox = o.bbox;
      dc.h = dc.w = dc.l = -1;
      dc.x = dc.y = dc.z = -1000;
      dc.rotation_y = -10;
      out.push_back(dc);
      continue;
    }
    o.type = type;
    o.truncation = full > 0 ? std::clamp(1.0 - inside / full, 0.0, 1.0) : 0.0;
    const double share = occluded_share(cloud, labels, g);
    o.occlusion = share < 0 ? 3 : share >= params.largely_occluded ? 2 : share >= params.partly_occluded ? 1 : 0;
    o.alpha = wrap_angle(o.rotation_y - std::atan2(o.x, o.z));  // the observation angle: heading relative to the viewing ray
    out.push_back(o);
  }
  return out;
}

}  // namespace psa::synth
