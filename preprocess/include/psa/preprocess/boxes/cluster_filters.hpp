#pragma once
// Common-sense cluster rejection (MODEST, You et al. 2022; PSA-SSL's filter_labels / is_valid_cluster).
// Every cluster gets a verdict: "accepted" or the tag of the first test it fails, in this order:
//   too_few_pts    fewer than min_points points
//   vol_too_big    axis-aligned extent volume of the points above max_extent_volume
//   vol_too_small  ... below min_extent_volume
//   floating       lowest point more than max_lowest_height above the local ground
//   below_ground   highest point less than min_highest_height above the local ground
//   h_too_small    z extent below min_height
//   h_too_big      z extent above max_height
//   vol_too_big / vol_too_small again for the fitted box volume (l w h) outside [min_box_volume, max_box_volume]
// Rejected clusters keep their box; the tag travels with it in the box cache so a trainer can choose.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "psa/common/box3d.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/config.hpp"
#include "psa/common/point_cloud.hpp"

namespace psa::preprocess {

namespace reject {
inline constexpr std::string_view too_few_pts = "too_few_pts";
inline constexpr std::string_view vol_too_big = "vol_too_big";
inline constexpr std::string_view vol_too_small = "vol_too_small";
inline constexpr std::string_view floating = "floating";
inline constexpr std::string_view below_ground = "below_ground";
inline constexpr std::string_view h_too_small = "h_too_small";
inline constexpr std::string_view h_too_big = "h_too_big";
}  // namespace reject

// Thresholds; a limit of 0 switches its test off. Defaults: preset "psa" (the reference code's variant A).
struct ClusterFilterParams {
  int min_points = 10;             // fewer points: too_few_pts (reference and MODEST: 10)
  double min_extent_volume = 0.1;  // m^3, extent volume (product of the points' x, y, z ranges) below: vol_too_small
  double max_extent_volume = 0;    // m^3, extent volume above: vol_too_big (0 = no limit; reference variant B: 400)
  bool use_ground = true;          // run the floating / below_ground tests (skipped when a frame has no ground)
  double max_lowest_height = 1.0;  // m above the local ground; a higher lowest point: floating (MODEST: 1.0)
  double min_highest_height = 0.5; // m above the local ground; a lower highest point: below_ground (MODEST: 0.5)
  double min_height = 0.4;         // m, z extent below: h_too_small (reference variant A: 0.4; 0 = off)
  double max_height = 0;           // m, z extent above: h_too_big (0 = off; the reference never enabled it)
  double min_box_volume = 0;       // m^3, fitted box volume below: vol_too_small (MODEST: 0.5; 0 = off)
  double max_box_volume = 0;       // m^3, fitted box volume above: vol_too_big (MODEST: 120; 0 = off)

  void validate() const;  // psa::UsageError naming the offending value
};

// Named presets:
//   "psa"    the PSA-SSL reference code's filters before its Oct 2024 "remove filtering" commit: 10 points,
//            extent volume >= 0.1 m^3, floating / below_ground at 1.0 / 0.5 m, height >= 0.4 m
//   "modest" MODEST's thresholds (generate_mask.yaml), which the paper says it follows: 10 points, floating /
//            below_ground at 1.0 / 0.5 m, fitted box volume within [0.5, 120] m^3
//   "none"   no rejection (only clusters without a single point are too_few_pts)
// Unknown names throw psa::UsageError listing these.
ClusterFilterParams cluster_filter_preset(const std::string& name);
std::vector<std::string> cluster_filter_preset_names();

config::Params bind_params(ClusterFilterParams& p);

// What the filters look at, measured once per cluster.
struct ClusterStats {
  std::size_t points = 0;                          // finite points of the cluster
  float min_x = 0, max_x = 0, min_y = 0, max_y = 0, min_z = 0, max_z = 0;  // extents, m
  float lowest_x = 0, lowest_y = 0, lowest_z = 0;  // the lowest point (first of equals), m
  std::optional<double> ground_z;                  // local ground height near the lowest point, m

  double extent_volume() const {
    return static_cast<double>(max_x - min_x) * (max_y - min_y) * (max_z - min_z);
  }
  double height() const { return static_cast<double>(max_z) - min_z; }
};

// Extents and lowest point of cloud points `indices` (all finite; the caller drops others). ground_z is
// left empty. Throws psa::Error naming an index outside the cloud.
ClusterStats measure_cluster(const PointCloud& cloud, std::span<const std::uint32_t> indices);

struct FilterVerdict {
  std::string tag{cache::kAcceptedTag};  // cache::kAcceptedTag or a reject:: tag
  std::string reason;  // for people, with the numbers: "extent volume 0.031 m^3 < 0.1"; empty if accepted
  bool accepted() const { return tag == cache::kAcceptedTag; }
};

// Applies the tests in the order above; `box` is the fitted box (for the box-volume test).
FilterVerdict apply_cluster_filters(const ClusterStats& stats, const Box3D& box, const ClusterFilterParams& params);

}  // namespace psa::preprocess
