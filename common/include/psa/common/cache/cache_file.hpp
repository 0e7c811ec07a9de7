#pragma once
// A cache file as header + opaque payload: the layer the cluster and box caches are built on. It owns
// the checks every cache kind shares (magic, version, sizes, both checksums) and the atomic write.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "psa/common/cache/cache_header.hpp"

namespace psa::cache {

struct RawCache {
  CacheHeader header;   // verified header
  std::string payload;  // verified payload bytes (checksum matches header.payload_checksum)
};

// Writes header + payload atomically (temp file + rename; a failed write leaves no file behind) and
// returns the header as written, whose content_id() a derived cache can record as its dependency.
CacheHeader write_cache_file(const std::filesystem::path& path, CacheKind kind, std::uint64_t point_count,
                             std::uint64_t record_count, const Provenance& provenance, std::string_view payload);

// Reads the whole file and verifies the header (see read_cache_header) and the payload checksum.
// With `expected`, a cache of another kind is an error. Throws psa::Error naming the failed check.
RawCache read_cache_file(const std::filesystem::path& path, std::optional<CacheKind> expected = std::nullopt);

}  // namespace psa::cache
