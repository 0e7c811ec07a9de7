#pragma once
// HDBSCAN (Campello, Moulavi, Sander 2013) in 3-D Euclidean space, with the cluster_selection_epsilon
// extension of Malzer & Baum (2020):
//   core distance = distance to the min_samples-th nearest other point (the hdbscan library's convention);
//   mutual reachability d_mr(a, b) = max(core(a), core(b), |a - b|);
//   exact minimum spanning tree of d_mr (Boruvka over a KD-tree), single-linkage hierarchy, condensed tree
//   with min_cluster_size, excess-of-mass ('eom') or 'leaf' selection, then the epsilon merge.
// Equal merge heights are merged in one step (a multi-way split), so the result does not depend on how ties
// in the spanning tree are broken. Labels: -1 noise, clusters 0..K-1 numbered by their smallest input index.
#include <cstdint>
#include <string>
#include <vector>

#include "psa/common/config.hpp"
#include "psa/common/point_cloud.hpp"

namespace psa::preprocess {

struct HdbscanParams {
  int min_cluster_size = 20;           // points; smallest cluster (PSA-SSL reference, after SegContrast's HDBSCAN helper)
  int min_samples = 0;                 // neighbours for the core distance; 0 = min_cluster_size (library default)
  double cluster_selection_epsilon = 0.25;  // m; clusters born below this distance merge upwards (SemanticKITTI 0.25)
  std::string cluster_selection_method = "eom";  // 'eom' (excess of mass) or 'leaf'
  bool allow_single_cluster = false;   // allow the root (everything) to be selected as one cluster
  int max_cluster_size = 0;            // points; larger clusters cannot be selected (eom); 0 = no limit
  int keep_largest = 0;                // keep only the N largest clusters, others become noise; 0 = all
  int leaf_size = 16;                  // KD-tree leaf size (speed only)
  bool simd = true;                    // AVX-512 kernels (kNN, MST leaf scans) where the CPU has it; same results
  bool approximate_mst = false;        // mimic hdbscan's approx_min_span_tree (stale bounds); NOT exact, API only

  void validate() const;  // psa::UsageError naming the offending value
  int effective_min_samples() const { return min_samples > 0 ? min_samples : min_cluster_size; }
};

config::Params bind_params(HdbscanParams& p);

struct MstEdge {
  std::uint32_t a, b;  // input indices
  double weight;       // mutual-reachability distance, m
};

struct HdbscanResult {
  std::vector<std::int32_t> labels;      // per input point: -1 noise, else cluster id
  int num_clusters = 0;
  std::vector<std::uint32_t> cluster_sizes;  // per cluster id
  std::vector<double> core_distance;     // per input point, m
  std::vector<MstEdge> mst;              // n - 1 edges, ascending weight
  double ms_knn = 0, ms_mst = 0, ms_tree = 0;  // stage timings
  int boruvka_rounds = 0;                // MST statistics, for benchmarks
  std::uint64_t boruvka_searches = 0;    // point queries that could not be pruned up front
};

// xyz: n points as x y z triples. Throws psa::Error if a coordinate is not finite (naming the point).
HdbscanResult hdbscan(const float* xyz, std::size_t n, const HdbscanParams& params);
// Clusters cloud points `subset` (e.g. the non-ground indices); labels are per subset entry.
HdbscanResult hdbscan(const PointCloud& cloud, const std::vector<std::uint32_t>& subset, const HdbscanParams& params);

// The cluster-extraction half, from a minimum spanning tree of the mutual-reachability graph (any MST:
// ties do not change the result). Exposed for tests and for callers with their own MST.
std::vector<std::int32_t> labels_from_mst(std::vector<MstEdge> mst, std::size_t n, const HdbscanParams& params);

}  // namespace psa::preprocess
