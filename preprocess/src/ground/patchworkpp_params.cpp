#include <cmath>

#include "psa/common/error.hpp"
#include "psa/preprocess/ground/patchworkpp_params.hpp"

namespace psa::preprocess {
namespace {
void require(bool ok, const std::string& what) {
  if (!ok) throw UsageError("invalid Patchwork++ parameter: " + what);
}
std::string num(double v) {
  std::string s = std::to_string(v);
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}
}  // namespace

void PatchworkppParams::validate() const {
  require(std::isfinite(sensor_height), "sensor_height " + num(sensor_height) + " is not finite");
  require(num_iter >= 1, "num_iter " + std::to_string(num_iter) + " < 1");
  require(num_lpr >= 1, "num_lpr " + std::to_string(num_lpr) + " < 1");
  require(num_min_pts >= 3, "num_min_pts " + std::to_string(num_min_pts) + " < 3 (a plane needs 3 points)");
  require(min_range >= 0 && max_range > min_range,
          "range (" + num(min_range) + ", " + num(max_range) + "] is empty or negative");
  require(th_seeds > 0 && th_dist > 0 && th_seeds_v > 0 && th_dist_v > 0, "thresholds must be > 0");
  require(num_zones >= 1 && num_zones <= 4, "num_zones " + std::to_string(num_zones) + " not in 1..4");
  require(static_cast<int>(num_sectors_each_zone.size()) == num_zones,
          "num_sectors_each_zone has " + std::to_string(num_sectors_each_zone.size()) + " entries, num_zones is " +
              std::to_string(num_zones));
  require(static_cast<int>(num_rings_each_zone.size()) == num_zones,
          "num_rings_each_zone has " + std::to_string(num_rings_each_zone.size()) + " entries, num_zones is " +
              std::to_string(num_zones));
  int total_rings = 0;
  for (int z = 0; z < num_zones; ++z) {
    require(num_sectors_each_zone[z] >= 1 && num_rings_each_zone[z] >= 1, "zones need >= 1 ring and sector");
    total_rings += num_rings_each_zone[z];
  }
  require(num_rings_of_interest >= 0 && num_rings_of_interest <= total_rings,
          "num_rings_of_interest " + std::to_string(num_rings_of_interest) + " not in 0.." + std::to_string(total_rings));
  require(static_cast<int>(elevation_thr.size()) >= num_rings_of_interest,
          "elevation_thr has " + std::to_string(elevation_thr.size()) + " entries, need num_rings_of_interest = " +
              std::to_string(num_rings_of_interest));
  require(static_cast<int>(flatness_thr.size()) >= num_rings_of_interest,
          "flatness_thr has " + std::to_string(flatness_thr.size()) + " entries, need num_rings_of_interest = " +
              std::to_string(num_rings_of_interest));
  require(rnr_ver_angle_thr > -90 && rnr_ver_angle_thr < 0,
          "rnr_ver_angle_thr " + num(rnr_ver_angle_thr) + " deg not in (-90, 0)");
  require(max_elevation_storage >= 1 && max_flatness_storage >= 1, "history storage must be >= 1");
  require(refine_trials >= 1, "refine_trials must be >= 1");
}

std::vector<std::string> patchworkpp_preset_names() { return {"upstream", "reference-code"}; }

PatchworkppParams patchworkpp_preset(const std::string& name) {
  PatchworkppParams p;
  if (name == "upstream") return p;
  if (name == "reference-code") {
    // PSA-SSL's values (barzanisar/DepthContrast@clean utils/estimate_ground.py); the sensor height is per dataset.
    p.num_lpr = 50;
    p.th_seeds = 0.5;
    p.min_range = 0.5;
    return p;
  }
  throw UsageError("unknown ground preset '" + name + "' (known: upstream, reference-code)");
}

config::Params bind_params(PatchworkppParams& p) {
  config::Params b;
  b.add("sensor_height", &p.sensor_height, "m, sensor above the ground")
      .add("num_iter", &p.num_iter, "plane-fitting iterations per patch")
      .add("num_lpr", &p.num_lpr, "lowest points averaged for the LPR height")
      .add("num_min_pts", &p.num_min_pts, "minimum points for a patch to be fitted")
      .add("th_seeds", &p.th_seeds, "m above the LPR height for ground seeds")
      .add("th_dist", &p.th_dist, "m, ground inlier distance")
      .add("th_seeds_v", &p.th_seeds_v, "m, R-VPF seed threshold")
      .add("th_dist_v", &p.th_dist_v, "m, R-VPF inlier distance")
      .add("max_range", &p.max_range, "m, farthest xy range considered")
      .add("min_range", &p.min_range, "m, nearest xy range considered")
      .add("uprightness_thr", &p.uprightness_thr, "minimum normal z of a ground plane")
      .add("rvpf_uprightness_margin", &p.rvpf_uprightness_margin, "R-VPF vertical test: n_z < uprightness_thr - margin")
      .add("adaptive_seed_selection_margin", &p.adaptive_seed_selection_margin, "zone-0 LPR skips z < margin*height")
      .add("num_zones", &p.num_zones, "concentric zones")
      .add("num_sectors_each_zone", &p.num_sectors_each_zone, "azimuth sectors per zone")
      .add("num_rings_each_zone", &p.num_rings_each_zone, "radial rings per zone")
      .add("num_rings_of_interest", &p.num_rings_of_interest, "near rings using A-GLE and TGR")
      .add("rnr_ver_angle_thr", &p.rnr_ver_angle_thr, "deg, RNR elevation-angle threshold")
      .add("rnr_intensity_thr", &p.rnr_intensity_thr, "RNR intensity threshold")
      .add("enable_rnr", &p.enable_rnr, "reflected-noise removal")
      .add("enable_rvpf", &p.enable_rvpf, "region-wise vertical plane fitting")
      .add("enable_tgr", &p.enable_tgr, "temporal ground revert")
      .add("max_elevation_storage", &p.max_elevation_storage, "A-GLE history length")
      .add("max_flatness_storage", &p.max_flatness_storage, "A-GLE history length")
      .add("elevation_thr", &p.elevation_thr, "m, initial A-GLE elevation thresholds")
      .add("flatness_thr", &p.flatness_thr, "initial A-GLE flatness thresholds")
      .add("adapt_sensor_height", &p.adapt_sensor_height, "A-GLE updates the sensor height")
      .add("refine", &p.refine, "RANSAC refinement of near ground (reference code, Waymo)")
      .add("refine_candidate_max_z", &p.refine_candidate_max_z, "m above nominal ground for candidates")
      .add("refine_candidate_x", &p.refine_candidate_x, "m, candidate |x| bound")
      .add("refine_candidate_y", &p.refine_candidate_y, "m, candidate |y| bound")
      .add("refine_min_candidates", &p.refine_min_candidates, "minimum candidates")
      .add("refine_dist", &p.refine_dist, "m, signed distance to become ground")
      .add("refine_apply_x", &p.refine_apply_x, "m, relabel |x| bound")
      .add("refine_apply_y", &p.refine_apply_y, "m, relabel |y| bound")
      .add("refine_trials", &p.refine_trials, "RANSAC iterations")
      .add("refine_seed", &p.refine_seed, "RANSAC seed");
  return b;
}

}  // namespace psa::preprocess
