#include "input_file.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>

#include "psa/common/error.hpp"

namespace psa::data::detail {

std::string read_input_file(const std::filesystem::path& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) throw Error("file does not exist", {path.string(), ""});
  if (std::filesystem::is_directory(status)) throw Error("is a directory, expected a file", {path.string(), ""});
  // One exact-size read: psa::read_file streams through an ostringstream, which regrows and copies its buffer,
  // and fresh pages are expensive on the VMs we run on (docs/datasets.md).
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw Error(std::string("cannot open for reading: ") + std::strerror(errno), {path.string(), ""});
  const std::streamoff size = in.tellg();
  if (size < 0) throw Error("cannot tell the file size", {path.string(), ""});
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.seekg(0);
  if (!in.read(bytes.data(), size))
    throw Error("read error after " + std::to_string(in.gcount()) + " of " + std::to_string(size) + " bytes",
                {path.string(), ""});
  return bytes;
}

std::size_t record_count(std::size_t bytes, std::size_t record_size, const std::filesystem::path& path,
                         std::string_view layout, std::string_view file_kind) {
  if (bytes % record_size != 0)
    throw Error("file size " + std::to_string(bytes) + " bytes is not a multiple of " + std::to_string(record_size) +
                    " (" + std::string(layout) + "); truncated or not " + std::string(file_kind),
                {path.string(), ""});
  return bytes / record_size;
}

}  // namespace psa::data::detail
