#pragma once
// One frame through psa-fitboxes: group the cluster cache's labels into clusters, measure each cluster,
// fit its box, run the common-sense filters, and produce one box-cache record per cluster id (accepted or
// with its rejection tag). Non-finite points are left out of every cluster.
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/config.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/preprocess/boxes/box_fit.hpp"
#include "psa/preprocess/boxes/cluster_filters.hpp"
#include "psa/preprocess/boxes/local_ground.hpp"

namespace psa::preprocess {

struct FrameBoxesParams {
  BoxFitParams fit;                                            // method and z range
  ClusterFilterParams filters = cluster_filter_preset("modest");  // the paper follows MODEST (docs/boxes.md)
  std::string filter_preset = "modest";                        // preset `filters` started from (provenance)
  LocalGroundParams ground;                                    // local ground estimate (floating, below_ground)

  void validate() const;  // psa::UsageError naming the offending value
  // Canonical text of every parameter (for the cache's parameter hash and metadata).
  std::string canonical_text();
};

// Binds "fit.*", "filters.*" and "ground.*" to config keys.
std::vector<std::pair<std::string, config::Params>> bind_params(FrameBoxesParams& p);

struct FrameBoxes {
  std::vector<cache::BoxRecord> records;  // one per cluster id, in id order
  std::vector<std::optional<double>> ground_z;  // per record: the local ground height under the cluster, m (none
                                                // without a ground index or ground points)
  std::size_t accepted = 0;               // records tagged accepted
  std::map<std::string, std::size_t> tag_counts;  // records per tag
  std::size_t ground_points = 0;          // points indexed for the local ground
  double ms_group = 0;                    // sorting the points into clusters
  double ms_ground = 0;                   // building the local ground index
  double ms_fit = 0;                      // fitting every cluster's box
  double ms_filter = 0;                   // cluster measurements, ground look-ups and filter tests
};

// Reusable per thread (holds the fitter's buffers).
class FrameBoxer {
 public:
  explicit FrameBoxer(const FrameBoxesParams& params);

  // `labels`: the cluster cache's per-point labels (-2 ground, -1 noise, >= 0 cluster id). Throws
  // psa::Error when sizes differ ("labels has X entries, cloud has Y points") or a label is below -2.
  FrameBoxes run(const PointCloud& cloud, std::span<const std::int32_t> labels);

  // The record of one cluster made of every point of `points` (all finite), with the local ground height given
  // instead of looked up: for clusters assembled outside a frame (the multi-frame unions of temporal_aggregation).
  cache::BoxRecord box_points(const PointCloud& points, std::int32_t cluster, std::optional<double> ground_z);

 private:
  // Measures, fits and filters cloud points `idx` as cluster `cluster`, appending to `out`; the ground height
  // comes from `known_ground_z` when given, else from `ground` near the cluster's lowest point.
  void box_cluster(const PointCloud& cloud, std::span<const std::uint32_t> idx, std::int32_t cluster, const LocalGround* ground, FrameBoxes& out,
                   std::optional<std::optional<double>> known_ground_z = std::nullopt);

  FrameBoxesParams params_;
  BoxFitter fitter_;
};

}  // namespace psa::preprocess
