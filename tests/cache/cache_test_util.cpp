#include "cache_test_util.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

namespace psa::test {
namespace fs = std::filesystem;

PointCloud small_cloud(std::size_t n, float offset) {
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    const auto f = static_cast<float>(i);
    c.push_back(offset + 0.5f * f, -0.25f * f, 0.1f * f - 1.7f, 0.01f * f);
  }
  return c;
}

fs::path write_frame(const fs::path& path, std::size_t n, float offset) {
  data::write_kitti_bin(path, small_cloud(n, offset));
  return path;
}

cache::Provenance provenance_for(const fs::path& frame, const std::string& params_text) {
  cache::Provenance p;
  p.source = file_identity(frame);
  p.params_hash = cache::hash_params(params_text);
  p.metadata_json = R"({"tool":"test","params":")" + params_text + R"("})";
  return p;
}

std::vector<std::int32_t> sample_labels(std::size_t n) {
  std::vector<std::int32_t> labels(n);
  for (std::size_t i = 0; i < n; ++i) labels[i] = static_cast<std::int32_t>(i % 5) - 2;  // -2 -1 0 1 2
  return labels;
}

void overwrite_bytes(const fs::path& path, std::size_t offset, const std::string& bytes) {
  std::string content = read_bytes(path);
  ASSERT_LE(offset + bytes.size(), content.size());
  content.replace(offset, bytes.size(), bytes);
  write_bytes(path, content);
}

void overwrite_u32(const fs::path& path, std::size_t offset, std::uint32_t v) {
  std::string b(4, '\0');
  for (int i = 0; i < 4; ++i) b[static_cast<std::size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xFF);
  overwrite_bytes(path, offset, b);
}

void overwrite_u64(const fs::path& path, std::size_t offset, std::uint64_t v) {
  std::string b(8, '\0');
  for (int i = 0; i < 8; ++i) b[static_cast<std::size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xFF);
  overwrite_bytes(path, offset, b);
}

void flip_byte(const fs::path& path, std::size_t offset) {
  std::string content = read_bytes(path);
  ASSERT_LT(offset, content.size());
  content[offset] = static_cast<char>(content[offset] ^ 0x5A);
  write_bytes(path, content);
}

void truncate_file(const fs::path& path, std::size_t size) { fs::resize_file(path, size); }

std::uint32_t read_u32_at(const fs::path& path, std::size_t offset) {
  const std::string content = read_bytes(path);
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<std::uint32_t>(static_cast<unsigned char>(content[offset + static_cast<std::size_t>(i)]))
         << (8 * i);
  return v;
}

void reseal(const fs::path& path) {
  const std::string content = read_bytes(path);
  const std::uint32_t header_size = read_u32_at(path, 12);
  ASSERT_LE(header_size, content.size());
  overwrite_u64(path, 112, hash64(content.data() + header_size, content.size() - header_size));
  const std::string resealed = read_bytes(path);
  overwrite_u64(path, header_size - 8, hash64(resealed.data(), header_size - 8));
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected a psa::Error, nothing was thrown";
  return "";
}

std::vector<fs::path> temp_files_in(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (is_atomic_temp_name(e.path())) out.push_back(e.path());
  return out;
}

}  // namespace psa::test
