#pragma once
// Cluster cache: one int32 label per point of a frame (-2 ground, -1 noise, >= 0 cluster id, the same
// convention as the oracle's .i32 files), plus the ground/noise/cluster counts and the size of every
// cluster, so later stages can skip small clusters without scanning the labels.
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "psa/common/cache/cache_header.hpp"

namespace psa::cache {

inline constexpr std::int32_t kGroundLabel = -2;  // removed by ground segmentation, never clustered
inline constexpr std::int32_t kNoiseLabel = -1;   // non-ground but in no cluster

struct ClusterCounts {
  std::uint64_t ground = 0;     // points labelled kGroundLabel
  std::uint64_t noise = 0;      // points labelled kNoiseLabel
  std::uint64_t clustered = 0;  // points with a cluster id
  std::uint64_t clusters = 0;   // cluster ids run 0 .. clusters-1 (= largest id + 1; an id may have no points)
};

// Counts `labels`; fills `cluster_sizes` (points per id) when given. Throws psa::Error naming the first
// label below -2 or cluster id not below labels.size() (index and value).
ClusterCounts count_cluster_labels(std::span<const std::int32_t> labels,
                                   std::vector<std::uint64_t>* cluster_sizes = nullptr);

struct ClusterCache {
  CacheHeader header;                        // verified header; point_count == labels.size()
  std::vector<std::int32_t> labels;          // per point: -2 ground, -1 noise, else cluster id
  ClusterCounts counts;                      // as stored, checked against the labels
  std::vector<std::uint64_t> cluster_sizes;  // points per cluster id, counts.clusters entries
};

// Writes the cache for a frame with labels.size() points; returns the header as written (its content_id()
// is what a box cache made from these clusters records as dependency). Atomic.
CacheHeader write_cluster_cache(const std::filesystem::path& path, std::span<const std::int32_t> labels,
                                const Provenance& provenance);

// Reads and verifies everything: header, payload checksum, payload layout, that every label is in range
// and that the stored counts and sizes agree with the labels. Throws psa::Error naming the failed check.
ClusterCache read_cluster_cache(const std::filesystem::path& path);

}  // namespace psa::cache
