#include "psa/common/cache/cluster_cache.hpp"

#include <string>

#include "byte_io.hpp"
#include "psa/common/cache/cache_file.hpp"
#include "psa/common/error.hpp"

namespace psa::cache {
namespace {

// Payload: ground, noise, clustered and cluster counts (4 x u64), cluster sizes (u64 each), labels (i32 each).
constexpr std::size_t kCountsSize = 4 * 8;

[[noreturn]] void fail(const std::string& message, const std::filesystem::path& path) {
  throw Error(message, {path.string(), ""});
}

void check_count(const char* what, std::uint64_t stored, std::uint64_t from_labels, const std::filesystem::path& path) {
  if (stored != from_labels)
    fail(std::string("counts inconsistent: payload says ") + std::to_string(stored) + " " + what +
             ", the labels have " + std::to_string(from_labels),
         path);
}

}  // namespace

ClusterCounts count_cluster_labels(std::span<const std::int32_t> labels, std::vector<std::uint64_t>* cluster_sizes) {
  ClusterCounts c;
  std::vector<std::uint64_t> sizes;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const std::int32_t v = labels[i];
    if (v == kGroundLabel) {
      ++c.ground;
    } else if (v == kNoiseLabel) {
      ++c.noise;
    } else if (v >= 0) {
      const auto id = static_cast<std::size_t>(v);
      // Ids come from clustering these points, so there are fewer than there are points; a larger one is
      // garbage, and would otherwise size the table of cluster sizes.
      if (id >= labels.size())
        throw Error("cluster id " + std::to_string(v) + " at point " + std::to_string(i) +
                    " is not below the point count " + std::to_string(labels.size()));
      if (id >= sizes.size()) sizes.resize(id + 1, 0);
      ++sizes[id];
      ++c.clustered;
    } else {
      throw Error("label " + std::to_string(v) + " at point " + std::to_string(i) +
                  " is invalid (-2 ground, -1 noise, >= 0 cluster id)");
    }
  }
  c.clusters = sizes.size();
  if (cluster_sizes) *cluster_sizes = std::move(sizes);
  return c;
}

CacheHeader write_cluster_cache(const std::filesystem::path& path, std::span<const std::int32_t> labels,
                                const Provenance& provenance) {
  std::vector<std::uint64_t> sizes;
  ClusterCounts counts;
  try {
    counts = count_cluster_labels(labels, &sizes);
  } catch (const Error& e) {
    throw e.with_context({path.string(), ""});
  }
  std::string payload;
  payload.reserve(kCountsSize + sizes.size() * 8 + labels.size() * 4);
  detail::ByteWriter w(payload);
  w.u64(counts.ground);
  w.u64(counts.noise);
  w.u64(counts.clustered);
  w.u64(counts.clusters);
  w.u64_array(sizes);
  w.i32_array(labels);
  return write_cache_file(path, CacheKind::cluster, labels.size(), counts.clusters, provenance, payload);
}

ClusterCache read_cluster_cache(const std::filesystem::path& path) {
  RawCache raw = read_cache_file(path, CacheKind::cluster);
  ClusterCache cache;
  cache.header = raw.header;
  const CacheHeader& h = cache.header;
  const std::string_view payload = raw.payload;

  // Sizes are checked in 64-bit arithmetic before anything is allocated; counts come from a verified
  // header, but a writer bug must still not turn into an out-of-bounds read.
  if (payload.size() < kCountsSize)
    fail("payload of " + std::to_string(payload.size()) + " bytes is shorter than the " +
             std::to_string(kCountsSize) + "-byte counts block",
         path);
  detail::ByteReader r(payload);
  cache.counts.ground = r.u64();
  cache.counts.noise = r.u64();
  cache.counts.clustered = r.u64();
  cache.counts.clusters = r.u64();
  if (cache.counts.clusters != h.record_count)
    fail("header says " + std::to_string(h.record_count) + " clusters, payload says " +
             std::to_string(cache.counts.clusters),
         path);
  const std::uint64_t remaining = r.remaining();
  if (h.point_count > remaining / 4 || h.record_count > remaining / 8 ||
      remaining != h.record_count * 8 + h.point_count * 4)
    fail("payload size " + std::to_string(payload.size()) + " does not match " + std::to_string(h.point_count) +
             " points and " + std::to_string(h.record_count) + " clusters (expected " +
             std::to_string(kCountsSize + h.record_count * 8 + h.point_count * 4) + ")",
         path);

  cache.cluster_sizes.resize(h.record_count);
  r.u64_array(cache.cluster_sizes.data(), cache.cluster_sizes.size());
  cache.labels.resize(h.point_count);
  r.i32_array(cache.labels.data(), cache.labels.size());

  std::vector<std::uint64_t> sizes;
  ClusterCounts recount;
  try {
    recount = count_cluster_labels(cache.labels, &sizes);
  } catch (const Error& e) {
    throw e.with_context({path.string(), ""});
  }
  check_count("ground points", cache.counts.ground, recount.ground, path);
  check_count("noise points", cache.counts.noise, recount.noise, path);
  check_count("clustered points", cache.counts.clustered, recount.clustered, path);
  // Trailing empty ids are legal (the writer derives the range from the largest id, so only a foreign
  // writer could produce them), hence sizes are compared over the stored range.
  if (recount.clusters > cache.counts.clusters)
    fail("label " + std::to_string(recount.clusters - 1) + " is outside the " + std::to_string(cache.counts.clusters) +
             " clusters the payload declares",
         path);
  sizes.resize(cache.counts.clusters, 0);
  for (std::size_t id = 0; id < sizes.size(); ++id)
    if (sizes[id] != cache.cluster_sizes[id])
      fail("counts inconsistent: payload says cluster " + std::to_string(id) + " has " +
               std::to_string(cache.cluster_sizes[id]) + " points, the labels have " + std::to_string(sizes[id]),
           path);
  return cache;
}

}  // namespace psa::cache
