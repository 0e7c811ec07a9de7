#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/preprocess/cluster/cluster_pipeline.hpp"

#include <chrono>
#include <cmath>

namespace psa::preprocess {
namespace {
}  // namespace

std::vector<std::pair<std::string, config::Params>> bind_params(ClusterPipelineParams& p) {
  config::Params input, top;
  input.add("z_offset", &p.input.z_offset, "m added to z before ground segmentation")
      .add("intensity_scale", &p.input.intensity_scale, "multiplies intensity (RNR uses the 0-1 scale)")
      .add("drop_zero_points", &p.input.drop_zero_points, "(0,0,0) no-return rows become noise");
  top.add("stateless_ground", &p.stateless_ground, "fresh A-GLE state per frame");
  std::vector<std::pair<std::string, config::Params>> out;
  out.emplace_back("input.", std::move(input));
  out.emplace_back("ground.", bind_params(p.ground));
  out.emplace_back("cluster.", bind_params(p.cluster));
  out.emplace_back("", std::move(top));
  return out;
}

std::string ClusterPipelineParams::canonical_text() {
  std::string text = "ground_preset: " + ground_preset + "\n";
  for (auto& [prefix, params] : bind_params(*this)) text += "# " + prefix + "\n" + params.to_yaml();
  return text;
}

void apply_dataset_defaults(ClusterPipelineParams& p, data::FrameFormat format) {
  switch (format) {
    case data::FrameFormat::nuscenes:
      p.cluster.cluster_selection_epsilon = 0.3;
      p.ground.sensor_height = 1.84;  // ../shared/data/real/README.md; the reference code passes 1.7
      p.input.intensity_scale = 1.0 / 255.0;
      break;
    case data::FrameFormat::waymo:
      p.cluster.cluster_selection_epsilon = 0.2;
      p.ground.sensor_height = 0.0;  // the Waymo vehicle frame has its origin on the ground
      break;
    default:
      p.cluster.cluster_selection_epsilon = 0.25;
      p.ground.sensor_height = 1.73;
      break;
  }
}

void condition_input(PointCloud& cloud, const ClusterPipelineParams& P) {
  if (P.input.z_offset != 0)
    for (auto& z : cloud.z) z = static_cast<float>(z + P.input.z_offset);
  if (P.input.intensity_scale != 1)
    for (auto& v : cloud.intensity) v = static_cast<float>(v * P.input.intensity_scale);
}

FrameClusters cluster_frame(PointCloud& cloud, PatchworkPP& ground, const ClusterPipelineParams& P) {
  FrameClusters out;
  condition_input(cloud, P);
  auto t0 = std::chrono::steady_clock::now();
  ground.set_stateless(P.stateless_ground);
  const GroundSegmentation seg = ground.estimate(cloud);
  out.ms_ground = ms_since(t0);

  out.labels.assign(cloud.size(), cache::kNoiseLabel);
  for (auto i : seg.ground) out.labels[i] = cache::kGroundLabel;
  std::vector<std::uint32_t> subset;
  subset.reserve(seg.nonground.size());
  for (auto i : seg.nonground) {
    const bool finite = std::isfinite(cloud.x[i]) && std::isfinite(cloud.y[i]) && std::isfinite(cloud.z[i]);
    const bool zero = cloud.x[i] == 0 && cloud.y[i] == 0 && cloud.z[i] == static_cast<float>(P.input.z_offset);
    if (!finite || (P.input.drop_zero_points && zero)) {
      ++out.dropped;
      continue;
    }
    subset.push_back(i);
  }
  t0 = std::chrono::steady_clock::now();
  const HdbscanResult hr = hdbscan(cloud, subset, P.cluster);
  out.ms_cluster = ms_since(t0);
  for (std::size_t k = 0; k < subset.size(); ++k) out.labels[subset[k]] = hr.labels[k];
  out.ground = seg.ground.size();
  out.clusters = static_cast<std::size_t>(hr.num_clusters);
  for (auto l : out.labels) {
    if (l == -1) ++out.noise;
    else if (l >= 0) ++out.clustered;
  }
  return out;
}

}  // namespace psa::preprocess
