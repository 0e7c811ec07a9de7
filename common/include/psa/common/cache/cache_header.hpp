#pragma once
// The versioned header every per-frame cache starts with (byte layout: docs/formats.md). It ties the cache
// to the frame file it was computed from (size + XXH3-64), to the parameters that produced it, and
// optionally to the upstream cache it was derived from, so a batch tool can tell whether a cache is still
// up to date without reading its payload.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "psa/common/hash.hpp"

namespace psa::cache {

// The only on-disk layout this build reads and writes.
inline constexpr std::uint32_t kFormatVersion = 1;
// Bytes before the metadata text: magic through payload checksum (docs/formats.md).
inline constexpr std::size_t kFixedHeaderSize = 120;
// Width of the NUL-padded tool version field.
inline constexpr std::size_t kToolVersionWidth = 32;
// Upper bound on the metadata text, so a corrupted size field cannot make a reader allocate gigabytes.
inline constexpr std::size_t kMaxMetadataSize = 1u << 20;

enum class CacheKind { cluster, box };

// "PSACLU01" / "PSABOX01": the first 8 bytes of the file.
std::string_view magic_of(CacheKind kind);
// "cluster" / "box", for messages and JSON.
std::string_view kind_name(CacheKind kind);
// Conventional file extensions: ".clu" and ".box".
std::string_view extension_of(CacheKind kind);

// What a cache was made from and by whom; supplied by the writer, checked by resume logic.
struct Provenance {
  FileIdentity source;                           // size and XXH3-64 of the source frame file (psa::file_identity)
  std::uint64_t params_hash = 0;                 // hash of the producing parameters (hash_params of their text)
  std::optional<std::uint64_t> dependency_hash;  // content_id() of the upstream cache; box caches: their cluster cache
  std::string tool_version;                      // producer version; empty = this build's ("psa-ssl <version>")
  std::string metadata_json = "{}";              // free-form JSON text (tool, params as text); must be deterministic
};

// A decoded header. Readers fill every field; writers compute the sizes and checksums.
struct CacheHeader {
  CacheKind kind = CacheKind::cluster;     // from the magic
  std::uint32_t format_version = 0;        // layout version, kFormatVersion
  std::uint32_t header_size = 0;           // bytes before the payload, a multiple of 8
  std::uint64_t point_count = 0;           // points of the source frame
  std::uint64_t record_count = 0;          // clusters (cluster cache) or boxes (box cache)
  Provenance provenance;                   // source identity, params hash, dependency, version, metadata
  std::uint64_t payload_size = 0;          // bytes after the header
  std::uint64_t payload_checksum = 0;      // XXH3-64 of the payload
  std::uint64_t header_checksum = 0;       // XXH3-64 of the header bytes before this field
};

// Hash of a canonical text of parameters (e.g. config::Params::to_yaml()), for Provenance::params_hash.
std::uint64_t hash_params(std::string_view canonical_text);

// Identity of a cache's whole content: its header checksum, which covers the payload checksum and every
// provenance field. Store it as the dependency_hash of caches derived from this one.
inline std::uint64_t content_id(const CacheHeader& header) { return header.header_checksum; }

// This build's version string, the default Provenance::tool_version.
std::string default_tool_version();

// Reads and verifies only the header of `path` (magic, version, sizes, header checksum, and that the file
// is exactly header + payload long); does not read the payload. Throws psa::Error naming the failed check.
CacheHeader read_cache_header(const std::filesystem::path& path);

}  // namespace psa::cache
