#pragma once
// Content hashes used to tie caches to their source frames and to checksum cache payloads (XXH3-64).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string_view>

namespace psa {

std::uint64_t hash64(const void* data, std::size_t size, std::uint64_t seed = 0);
inline std::uint64_t hash64(std::string_view s, std::uint64_t seed = 0) { return hash64(s.data(), s.size(), seed); }

// Size and content hash of a file: enough to detect that a cache is stale.
struct FileIdentity {
  std::uint64_t size = 0;
  std::uint64_t hash = 0;
  bool operator==(const FileIdentity&) const = default;
};

// Streams the file through XXH3; throws psa::Error naming the file if it cannot be read.
FileIdentity file_identity(const std::filesystem::path& path);

// Renders a 64-bit value as 16 lowercase hex digits.
std::string to_hex(std::uint64_t v);

}  // namespace psa
