#pragma once
// Box cache: one record per cluster of a frame, accepted or not: the fitted box, the cluster's point count,
// a rejection tag with a human-readable reason, and the fit method. Tags are strings, not an enum, so later
// stages can add their own without a format change. The header's dependency hash names the cluster cache
// the boxes were fitted to, so re-clustering a frame makes its boxes stale.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "psa/common/box3d.hpp"
#include "psa/common/cache/cache_header.hpp"

namespace psa::cache {

// The tag of a cluster that passed every rejection test.
inline constexpr std::string_view kAcceptedTag = "accepted";

struct BoxRecord {
  std::int32_t cluster = 0;          // cluster id in the frame's cluster cache (>= 0)
  Box3D box;                         // fitted box, sensor frame; all seven values finite
  std::uint64_t points = 0;          // points of the cluster
  std::string tag{kAcceptedTag};     // "accepted" or a rejection tag (too_few_pts, vol_too_big, ...); not empty
  std::string reason;                // why, for people: "volume 0.03 m^3 < 0.1"; empty when accepted
  std::string method;                // box fit method, e.g. "lshape-closeness"
  std::uint32_t aggregated_frames = 0;  // 0: fitted to this frame's cluster alone; N >= 2: to the union of one
                                        // object's clusters in N frames (psa-fitboxes --aggregate)

  bool accepted() const { return tag == kAcceptedTag; }
};

struct BoxCache {
  CacheHeader header;           // verified header; record_count == boxes.size()
  std::vector<BoxRecord> boxes;  // in the order written
};

// Writes the boxes of a frame with `point_count` points; set provenance.dependency_hash to the cluster
// cache's content_id(). Throws psa::Error on a negative cluster id, a non-finite box value or an empty tag
// (message names the record). Atomic; returns the header as written.
CacheHeader write_box_cache(const std::filesystem::path& path, std::uint64_t point_count,
                            std::span<const BoxRecord> boxes, const Provenance& provenance);

// Reads and verifies everything: header, payload checksum, record table size, string references and
// record values. Throws psa::Error naming the failed check.
BoxCache read_box_cache(const std::filesystem::path& path);

}  // namespace psa::cache
