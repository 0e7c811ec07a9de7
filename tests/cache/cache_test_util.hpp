#pragma once
// Helpers for the cache tests: small source frames, provenance, and byte-level corruption of cache files.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "psa/common/cache/cache_header.hpp"
#include "psa/common/point_cloud.hpp"

namespace psa::test {

// A deterministic cloud of n points.
PointCloud small_cloud(std::size_t n, float offset = 0.0f);
// Writes small_cloud(n, offset) as a KITTI .bin and returns its path.
std::filesystem::path write_frame(const std::filesystem::path& path, std::size_t n, float offset = 0.0f);
// Provenance tying a cache to `frame` and to the given parameter text.
cache::Provenance provenance_for(const std::filesystem::path& frame, const std::string& params_text = "eps: 0.25");

// Labels for n points with ground, noise and three clusters mixed.
std::vector<std::int32_t> sample_labels(std::size_t n);

// Byte surgery on an existing file.
void overwrite_bytes(const std::filesystem::path& path, std::size_t offset, const std::string& bytes);
void overwrite_u32(const std::filesystem::path& path, std::size_t offset, std::uint32_t v);
void overwrite_u64(const std::filesystem::path& path, std::size_t offset, std::uint64_t v);
void flip_byte(const std::filesystem::path& path, std::size_t offset);
void truncate_file(const std::filesystem::path& path, std::size_t size);
std::uint32_t read_u32_at(const std::filesystem::path& path, std::size_t offset);
// Recomputes the payload and header checksums after a deliberate edit, so a test can reach the checks
// that run after them (what a buggy writer, rather than a bit flip, would produce).
void reseal(const std::filesystem::path& path);

// The what() of the psa::Error `f` throws; fails the test (and returns "") if it throws nothing.
std::string error_of(const std::function<void()>& f);

// True if `needle` occurs in `haystack` (for checking error messages).
inline bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// Files in `dir` whose names mark them as atomic-write temporaries.
std::vector<std::filesystem::path> temp_files_in(const std::filesystem::path& dir);

}  // namespace psa::test
