#pragma once
// Encoding and verification of the cache header, shared by the header-only and the full readers.
// Private to the cache implementation.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "psa/common/cache/cache_header.hpp"

namespace psa::cache::detail {

// Builds the header bytes for a payload of `payload_size` bytes with checksum `payload_checksum`; fills
// `header` with every field as written. Throws psa::Error (context: `path`) on an over-long tool version
// or metadata text.
std::string encode_header(CacheKind kind, std::uint64_t point_count, std::uint64_t record_count,
                          const Provenance& provenance, std::uint64_t payload_size, std::uint64_t payload_checksum,
                          const std::filesystem::path& path, CacheHeader& header);

// How many leading bytes decode_header needs: the header size announced by the file, clamped to what a
// valid header can be, or kFixedHeaderSize when the prefix is too short to say.
std::size_t header_bytes_wanted(std::string_view prefix);

// Verifies and decodes a header. `head` holds the file's first bytes (at least header_bytes_wanted(head) of
// them, or the whole file if shorter); `file_size` is the whole file's size. Checks, in order: magic (and
// `expected` kind), format version, minimum size, header/metadata size consistency, header checksum, flags,
// and that the file is exactly header + payload long. Throws psa::Error naming the failed check.
CacheHeader decode_header(std::string_view head, std::uint64_t file_size, std::optional<CacheKind> expected,
                          const std::filesystem::path& path);

}  // namespace psa::cache::detail
