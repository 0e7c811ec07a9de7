#include "psa/common/error.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"

#include <cmath>

namespace psa::preprocess {

void HdbscanParams::validate() const {
  auto fail = [](const std::string& m) { throw UsageError("invalid HDBSCAN parameter: " + m); };
  if (min_cluster_size < 2) fail("min_cluster_size " + std::to_string(min_cluster_size) + " < 2");
  if (min_samples < 0) fail("min_samples " + std::to_string(min_samples) + " < 0");
  if (!(cluster_selection_epsilon >= 0) || !std::isfinite(cluster_selection_epsilon))
    fail("cluster_selection_epsilon " + std::to_string(cluster_selection_epsilon) + " must be finite and >= 0");
  if (cluster_selection_method != "eom" && cluster_selection_method != "leaf")
    fail("cluster_selection_method '" + cluster_selection_method + "' (valid: eom, leaf)");
  if (max_cluster_size < 0) fail("max_cluster_size " + std::to_string(max_cluster_size) + " < 0");
  if (keep_largest < 0) fail("keep_largest " + std::to_string(keep_largest) + " < 0");
  if (leaf_size < 1) fail("leaf_size " + std::to_string(leaf_size) + " < 1");
}

config::Params bind_params(HdbscanParams& p) {
  config::Params b;
  b.add("min_cluster_size", &p.min_cluster_size, "points, smallest cluster")
      .add("min_samples", &p.min_samples, "neighbours for the core distance (0 = min_cluster_size)")
      .add("eps", &p.cluster_selection_epsilon, "m, cluster_selection_epsilon")
      .add_choice("method", &p.cluster_selection_method, {"eom", "leaf"}, "cluster selection")
      .add("allow_single_cluster", &p.allow_single_cluster, "allow one cluster of everything")
      .add("max_cluster_size", &p.max_cluster_size, "points, largest selectable cluster (0 = no limit)")
      .add("keep_largest", &p.keep_largest, "keep only the N largest clusters (0 = all)")
      .add("leaf_size", &p.leaf_size, "KD-tree leaf size")
      .add("simd", &p.simd, "AVX-512 kernels where the CPU has it (same results, speed only)");
  return b;
}

}  // namespace psa::preprocess
