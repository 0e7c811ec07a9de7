#pragma once
// One frame through psa-cluster's pipeline: input conditioning, Patchwork++ ground segmentation, HDBSCAN on
// the non-ground points, and the per-point labels of the cluster cache (-2 ground, -1 noise, >= 0 cluster).
#include <cstdint>
#include <string>
#include <vector>

#include "psa/common/config.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/data/frame_format.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/ground/patchworkpp.hpp"

namespace psa::preprocess {

struct InputParams {
  double z_offset = 0.0;          // m added to z before ground segmentation (e.g. -1.6 for the Ouster sample)
  double intensity_scale = 1.0;   // multiplies intensity for RNR, whose threshold is on KITTI's 0-1 scale
  bool drop_zero_points = true;   // (0,0,0) rows are no-returns of organised scans: label them noise, never cluster
};

struct ClusterPipelineParams {
  InputParams input;
  PatchworkppParams ground = patchworkpp_preset("reference-code");
  HdbscanParams cluster;
  bool stateless_ground = true;   // true: fresh A-GLE state per frame (what the reference code runs)
  std::string ground_preset = "reference-code";  // name of the preset `ground` started from (for provenance)

  // Canonical text of every parameter (for the cache's parameter hash and metadata).
  std::string canonical_text();
};

// Per-dataset defaults where the reference code and the paper differ by dataset: eps 0.25 / 0.3 / 0.2 and
// sensor height 1.73 / 1.84 / 0 for SemanticKITTI-KITTI / nuScenes / Waymo, and nuScenes' 0-255 intensity
// rescaled for RNR. Applied before configuration files and command-line options.
void apply_dataset_defaults(ClusterPipelineParams& p, data::FrameFormat format);

// Binds "input.*", "ground.*", "cluster.*" and "stateless_ground" to config keys.
std::vector<std::pair<std::string, config::Params>> bind_params(ClusterPipelineParams& p);

struct FrameClusters {
  std::vector<std::int32_t> labels;  // per point
  std::size_t ground = 0, noise = 0, clustered = 0, clusters = 0, dropped = 0;
  double ms_ground = 0, ms_cluster = 0;
};

// The input conditioning cluster_frame applies first: z offset and intensity scale, in place.
void condition_input(PointCloud& cloud, const ClusterPipelineParams& params);

// `ground` is the estimator (its A-GLE state advances unless stateless). `cloud` is modified in place by the
// input conditioning (z offset, intensity scale).
FrameClusters cluster_frame(PointCloud& cloud, PatchworkPP& ground, const ClusterPipelineParams& params);

}  // namespace psa::preprocess
