#pragma once
// Parameters of Patchwork++ ground segmentation (Lee, Lim, Myung, IROS 2022).
// Defaults are the upstream library's (url-kaist/patchwork-plusplus, include/patchwork/patchworkpp.h).
#include <cstdint>
#include <string>
#include <vector>

#include "psa/common/config.hpp"

namespace psa::preprocess {

struct PatchworkppParams {
  double sensor_height = 1.723;     // m, sensor above the ground; used by RNR, the zone-0 seed margin and A-GLE
  int num_iter = 3;                 // plane-fitting iterations per patch (R-GPF and R-VPF)
  int num_lpr = 20;                 // lowest points averaged for the LPR height of a patch
  int num_min_pts = 10;             // patches with fewer points are all non-ground
  double th_seeds = 0.125;          // m above the LPR height for a point to be a ground seed
  double th_dist = 0.125;           // m, ground inlier distance to the patch plane
  double th_seeds_v = 0.25;         // m, seed threshold for the vertical-plane search (R-VPF)
  double th_dist_v = 0.1;           // m, inlier distance to a vertical plane (R-VPF)
  double max_range = 80.0;          // m (xy); farther points are non-ground
  double min_range = 2.7;           // m (xy); nearer points (ego vehicle) are non-ground
  double uprightness_thr = 0.707;   // minimum plane normal z for a ground patch (cos 45 deg)
  double rvpf_uprightness_margin = 0.0;  // R-VPF: vertical if n_z < uprightness_thr - margin (upstream: margin 0)
  double adaptive_seed_selection_margin = -1.2;  // zone 0 skips points below margin * sensor_height for the LPR
  int num_zones = 4;                               // concentric zones
  std::vector<int> num_sectors_each_zone{16, 32, 54, 32};  // azimuth sectors per zone
  std::vector<int> num_rings_each_zone{2, 4, 4, 4};        // radial rings per zone
  int num_rings_of_interest = 4;    // near rings that use the A-GLE thresholds and TGR
  double rnr_ver_angle_thr = -15.0; // deg; RNR only considers points below this elevation angle
  double rnr_intensity_thr = 0.2;   // RNR only removes points darker than this (KITTI 0-1 intensity scale)
  bool enable_rnr = true;           // reflected-noise removal
  bool enable_rvpf = true;          // region-wise vertical plane fitting in zone 0
  bool enable_tgr = true;           // temporal ground revert
  int max_elevation_storage = 1000; // A-GLE history length per ring
  int max_flatness_storage = 1000;  // A-GLE history length per ring
  std::vector<double> elevation_thr{0, 0, 0, 0};  // m, initial A-GLE elevation thresholds per near ring
  std::vector<double> flatness_thr{0, 0, 0, 0};   // initial A-GLE flatness thresholds per near ring
  bool adapt_sensor_height = true;  // A-GLE replaces sensor_height by -(mean ring-0 elevation) after each frame

  // Optional RANSAC refinement of near ground among the non-ground points (the reference code's Waymo `refine`).
  bool refine = false;                      // off by default; the reference code refines Waymo only (nuScenes: off)
  double refine_candidate_max_z = 0.5;      // m; candidates lie below this height above the nominal ground (z + sensor_height)
  double refine_candidate_x = 20.0;         // m, candidates |x| < this
  double refine_candidate_y = 10.0;         // m, candidates |y| < this
  int refine_min_candidates = 50;           // fewer candidates: skip the refinement
  double refine_dist = 0.15;                // m, signed distance below which a point becomes ground
  double refine_apply_x = 30.0;             // m, only points with |x| < this are relabelled
  double refine_apply_y = 20.0;             // m, only points with |y| < this are relabelled
  int refine_trials = 100;                  // RANSAC iterations (sklearn default max_trials)
  std::uint64_t refine_seed = 0;                // RNG seed for the RANSAC samples

  // Throws psa::UsageError with the offending value for anything inconsistent.
  void validate() const;
};

// Named presets: "upstream" (library defaults), "reference-code" (what the PSA-SSL code runs: num_lpr 50,
// th_seeds 0.5, min_range 0.5 in utils/estimate_ground.py). Unknown name -> psa::UsageError listing the presets.
PatchworkppParams patchworkpp_preset(const std::string& name);
std::vector<std::string> patchworkpp_preset_names();

// Binds every field to a config key (e.g. "num_lpr"), for YAML files and --set.
config::Params bind_params(PatchworkppParams& p);

}  // namespace psa::preprocess
