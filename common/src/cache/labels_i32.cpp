#include "psa/common/cache/labels_i32.hpp"

#include "byte_io.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::cache {

std::string encode_i32(std::span<const std::int32_t> values) {
  std::string bytes;
  bytes.reserve(values.size_bytes());
  detail::ByteWriter(bytes).i32_array(values);
  return bytes;
}

void write_i32_file(const std::filesystem::path& path, std::span<const std::int32_t> values) {
  write_file_atomic(path, encode_i32(values));
}

std::vector<std::int32_t> read_i32_file(const std::filesystem::path& path, std::int64_t expected_count) {
  const std::string bytes = read_file(path);
  if (bytes.size() % 4 != 0)
    throw Error("file size " + std::to_string(bytes.size()) +
                    " bytes is not a multiple of 4 (one int32 per entry); truncated or not an .i32 file",
                {path.string(), ""});
  const std::size_t n = bytes.size() / 4;
  if (expected_count >= 0 && n != static_cast<std::size_t>(expected_count))
    throw Error("file has " + std::to_string(n) + " entries, expected " + std::to_string(expected_count),
                {path.string(), ""});
  std::vector<std::int32_t> values(n);
  detail::ByteReader(bytes).i32_array(values.data(), n);
  return values;
}

}  // namespace psa::cache
