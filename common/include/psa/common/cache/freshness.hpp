#pragma once
// Does a cache still belong to its frame? Checks of a cache's stored provenance against the source frame
// on disk, the current parameters and the upstream cache, for verification tools and for resume logic
// in batch tools ("skip frames whose cache is up to date").
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "psa/common/cache/cache_header.hpp"
#include "psa/common/hash.hpp"

namespace psa::cache {

// Throws psa::Error (file: `cache_path`) "stale: source frame changed (...)" when `source` differs in size
// or content hash from the identity stored in `header`.
void verify_source(const CacheHeader& header, const FileIdentity& source, const std::filesystem::path& source_path,
                   const std::filesystem::path& cache_path = {});
// Hashes the frame file first; throws if it cannot be read.
void verify_source(const CacheHeader& header, const std::filesystem::path& source_path,
                   const std::filesystem::path& cache_path = {});
// Reads the cache's header, then as above.
void verify_source(const std::filesystem::path& cache_path, const std::filesystem::path& source_path);

// Throws psa::Error "point count N does not match source frame's M" when they differ.
void check_point_count(const CacheHeader& header, std::uint64_t frame_points,
                       const std::filesystem::path& cache_path = {});

struct Freshness {
  bool up_to_date = false;  // true: the cache can be reused as it is
  std::string reason;       // why not, e.g. "stale: parameters changed (...)"; empty when up to date
  explicit operator bool() const { return up_to_date; }
};

// Cheap resume check: reads only the cache header (magic, version, sizes, header checksum; not the
// payload) and compares source identity, parameters hash and, when given, the dependency hash (the
// content_id() of the upstream cache). Never throws: a missing or corrupt cache is "not up to date".
Freshness is_up_to_date(const std::filesystem::path& cache_path, const FileIdentity& source,
                        std::uint64_t params_hash,
                        std::optional<std::uint64_t> dependency_hash = std::nullopt) noexcept;
// Hashes the source frame first (an unreadable source is "not up to date", with the reason).
Freshness is_up_to_date(const std::filesystem::path& cache_path, const std::filesystem::path& source_path,
                        std::uint64_t params_hash,
                        std::optional<std::uint64_t> dependency_hash = std::nullopt) noexcept;

}  // namespace psa::cache
