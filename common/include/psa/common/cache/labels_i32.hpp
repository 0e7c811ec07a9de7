#pragma once
// The .i32 export: one little-endian int32 per point, nothing else (-2 ground, -1 noise, >= 0 cluster id;
// the per-point convention of the reference oracle's <frame>.hdbscan_eps<E>.i32 files). Their
// <frame>.ground.i32 / .nonground.i32 files use the same encoding for point indices instead.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace psa::cache {

// The bytes of an .i32 file holding `values`.
std::string encode_i32(std::span<const std::int32_t> values);
// Writes `values` as an .i32 file, atomically.
void write_i32_file(const std::filesystem::path& path, std::span<const std::int32_t> values);
// Reads an .i32 file; throws psa::Error naming the file if its size is not a multiple of 4 or, when
// expected_count >= 0, if it holds a different number of values (message carries both numbers).
std::vector<std::int32_t> read_i32_file(const std::filesystem::path& path, std::int64_t expected_count = -1);

}  // namespace psa::cache
