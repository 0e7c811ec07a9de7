#pragma once
// Private helpers shared by the binary frame readers.
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

namespace psa::data::detail {

// Reads a whole input file. Missing paths and directories are rejected up front: std::ifstream opens a
// directory and reads 0 bytes, which would otherwise pass as a valid empty frame.
std::string read_input_file(const std::filesystem::path& path);

// Number of `record_size`-byte records in a file of `bytes` bytes. Throws psa::Error naming the file, the
// `layout` (e.g. "float32 x, y, z, intensity per point") and the `file_kind` (e.g. "a KITTI .bin") when the
// size is not a whole number of records.
std::size_t record_count(std::size_t bytes, std::size_t record_size, const std::filesystem::path& path,
                         std::string_view layout, std::string_view file_kind);

}  // namespace psa::data::detail
