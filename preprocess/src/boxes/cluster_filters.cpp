#include "psa/preprocess/boxes/cluster_filters.hpp"

#include <cmath>
#include <cstdio>

#include "psa/common/error.hpp"

namespace psa::preprocess {
namespace {

// Short decimal text for reasons: "0.031", "120".
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

FilterVerdict reject_with(std::string_view tag, std::string reason) {
  FilterVerdict v;
  v.tag = std::string(tag);
  v.reason = std::move(reason);
  return v;
}

}  // namespace

void ClusterFilterParams::validate() const {
  auto fail = [](const std::string& m) { throw UsageError("invalid cluster filter parameter: " + m); };
  if (min_points < 0) fail("min_points " + std::to_string(min_points) + " < 0");
  const std::pair<const char*, double> limits[] = {
      {"min_extent_volume", min_extent_volume}, {"max_extent_volume", max_extent_volume},
      {"min_height", min_height},               {"max_height", max_height},
      {"min_box_volume", min_box_volume},       {"max_box_volume", max_box_volume}};
  for (const auto& [name, v] : limits)
    if (!std::isfinite(v) || v < 0) fail(std::string(name) + " " + num(v) + " must be finite and >= 0 (0 = off)");
  if (!std::isfinite(max_lowest_height)) fail("max_lowest_height must be finite");
  if (!std::isfinite(min_highest_height)) fail("min_highest_height must be finite");
  if (max_extent_volume > 0 && max_extent_volume < min_extent_volume)
    fail("max_extent_volume " + num(max_extent_volume) + " < min_extent_volume " + num(min_extent_volume));
  if (max_height > 0 && max_height < min_height)
    fail("max_height " + num(max_height) + " < min_height " + num(min_height));
  if (max_box_volume > 0 && max_box_volume < min_box_volume)
    fail("max_box_volume " + num(max_box_volume) + " < min_box_volume " + num(min_box_volume));
}

ClusterFilterParams cluster_filter_preset(const std::string& name) {
  ClusterFilterParams p;  // the defaults are "psa"
  if (name == "psa") return p;
  if (name == "modest") {
    p.min_extent_volume = 0;
    p.min_height = 0;
    p.min_box_volume = 0.5;
    p.max_box_volume = 120;
    return p;
  }
  if (name == "none") {
    p.min_points = 1;
    p.min_extent_volume = 0;
    p.use_ground = false;
    p.min_height = 0;
    return p;
  }
  throw UsageError("unknown cluster filter preset '" + name + "' (valid: psa, modest, none)");
}

std::vector<std::string> cluster_filter_preset_names() { return {"psa", "modest", "none"}; }

config::Params bind_params(ClusterFilterParams& p) {
  config::Params b;
  b.add("min_points", &p.min_points, "fewer points: too_few_pts")
      .add("min_extent_volume", &p.min_extent_volume, "m^3, points' extent volume below: vol_too_small (0 = off)")
      .add("max_extent_volume", &p.max_extent_volume, "m^3, points' extent volume above: vol_too_big (0 = off)")
      .add("use_ground", &p.use_ground, "run the floating / below_ground tests against the local ground")
      .add("max_lowest_height", &p.max_lowest_height, "m, lowest point higher above the ground: floating")
      .add("min_highest_height", &p.min_highest_height, "m, highest point lower above the ground: below_ground")
      .add("min_height", &p.min_height, "m, z extent below: h_too_small (0 = off)")
      .add("max_height", &p.max_height, "m, z extent above: h_too_big (0 = off)")
      .add("min_box_volume", &p.min_box_volume, "m^3, fitted box volume below: vol_too_small (0 = off)")
      .add("max_box_volume", &p.max_box_volume, "m^3, fitted box volume above: vol_too_big (0 = off)");
  return b;
}

ClusterStats measure_cluster(const PointCloud& cloud, std::span<const std::uint32_t> indices) {
  ClusterStats s;
  s.points = indices.size();
  if (indices.empty()) return s;
  for (std::uint32_t i : indices)
    if (i >= cloud.size())
      throw Error("cluster point index " + std::to_string(i) + " outside the cloud of " +
                  std::to_string(cloud.size()) + " points");
  const std::uint32_t first = indices[0];
  s.min_x = s.max_x = cloud.x[first];
  s.min_y = s.max_y = cloud.y[first];
  s.min_z = s.max_z = cloud.z[first];
  std::uint32_t lowest = first;
  for (std::uint32_t i : indices) {
    s.min_x = std::min(s.min_x, cloud.x[i]);
    s.max_x = std::max(s.max_x, cloud.x[i]);
    s.min_y = std::min(s.min_y, cloud.y[i]);
    s.max_y = std::max(s.max_y, cloud.y[i]);
    s.max_z = std::max(s.max_z, cloud.z[i]);
    if (cloud.z[i] < s.min_z) {
      s.min_z = cloud.z[i];
      lowest = i;
    }
  }
  s.lowest_x = cloud.x[lowest];
  s.lowest_y = cloud.y[lowest];
  s.lowest_z = cloud.z[lowest];
  return s;
}

FilterVerdict apply_cluster_filters(const ClusterStats& s, const Box3D& box, const ClusterFilterParams& p) {
  // A cluster without points has no geometry to judge, whatever the thresholds.
  if (s.points == 0 || s.points < static_cast<std::size_t>(std::max(p.min_points, 0)))
    return reject_with(reject::too_few_pts, std::to_string(s.points) + " points < " + std::to_string(p.min_points));
  const double extent_volume = s.extent_volume();
  if (p.max_extent_volume > 0 && extent_volume > p.max_extent_volume)
    return reject_with(reject::vol_too_big,
                       "extent volume " + num(extent_volume) + " m^3 > " + num(p.max_extent_volume));
  if (p.min_extent_volume > 0 && extent_volume < p.min_extent_volume)
    return reject_with(reject::vol_too_small,
                       "extent volume " + num(extent_volume) + " m^3 < " + num(p.min_extent_volume));
  if (p.use_ground && s.ground_z) {
    const double lowest = s.min_z - *s.ground_z, highest = s.max_z - *s.ground_z;
    if (lowest > p.max_lowest_height)
      return reject_with(reject::floating, "lowest point " + num(lowest) + " m above the ground > " +
                                               num(p.max_lowest_height));
    if (highest < p.min_highest_height)
      return reject_with(reject::below_ground, "highest point " + num(highest) + " m above the ground < " +
                                                   num(p.min_highest_height));
  }
  const double h = s.height();
  if (p.min_height > 0 && h < p.min_height)
    return reject_with(reject::h_too_small, "height " + num(h) + " m < " + num(p.min_height));
  if (p.max_height > 0 && h > p.max_height)
    return reject_with(reject::h_too_big, "height " + num(h) + " m > " + num(p.max_height));
  const double box_volume = box.volume();
  if (p.max_box_volume > 0 && box_volume > p.max_box_volume)
    return reject_with(reject::vol_too_big, "box volume " + num(box_volume) + " m^3 > " + num(p.max_box_volume));
  if (p.min_box_volume > 0 && box_volume < p.min_box_volume)
    return reject_with(reject::vol_too_small, "box volume " + num(box_volume) + " m^3 < " + num(p.min_box_volume));
  return {};
}

}  // namespace psa::preprocess
