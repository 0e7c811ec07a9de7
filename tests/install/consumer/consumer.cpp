// Clusters two well-separated blobs with the installed HDBSCAN and reads the installed learning map.
#include <cstdio>
#include <vector>

#include "psa/common/version.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"

int main() {
  std::vector<float> xyz;
  for (int blob = 0; blob < 2; ++blob)
    for (int i = 0; i < 30; ++i) {
      xyz.push_back(10.0f * blob + 0.01f * static_cast<float>(i % 5));
      xyz.push_back(0.01f * static_cast<float>(i / 5));
      xyz.push_back(0.0f);
    }
  psa::preprocess::HdbscanParams params;
  params.min_cluster_size = 5;
  params.min_samples = 5;
  const auto result = psa::preprocess::hdbscan(xyz.data(), xyz.size() / 3, params);
  const auto& map = psa::data::learning_map("semantickitti");
  std::printf("psa-ssl %s: %d clusters, %d learning classes\n", psa::kVersion, result.num_clusters, map.num_classes());
  return result.num_clusters == 2 ? 0 : 1;
}
