#include "psa/common/cache/cache_header.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <system_error>

#include "header_codec.hpp"
#include "psa/common/error.hpp"
#include "psa/common/version.hpp"

namespace psa::cache {

std::string_view magic_of(CacheKind kind) {
  switch (kind) {
    case CacheKind::cluster: return "PSACLU01";
    case CacheKind::box: return "PSABOX01";
  }
  return "????????";
}

std::string_view kind_name(CacheKind kind) {
  switch (kind) {
    case CacheKind::cluster: return "cluster";
    case CacheKind::box: return "box";
  }
  return "unknown";
}

std::string_view extension_of(CacheKind kind) {
  switch (kind) {
    case CacheKind::cluster: return ".clu";
    case CacheKind::box: return ".box";
  }
  return "";
}

std::uint64_t hash_params(std::string_view canonical_text) {
  // A fixed seed separates parameter hashes from content hashes of the same bytes.
  constexpr std::uint64_t kParamsSeed = 0x7073612d70617261ull;  // "psa-para"
  return hash64(canonical_text, kParamsSeed);
}

std::string default_tool_version() { return std::string("psa-ssl ") + kVersion; }

CacheHeader read_cache_header(const std::filesystem::path& path) {
  std::error_code ec;
  const std::uintmax_t file_size = std::filesystem::file_size(path, ec);
  if (ec) throw Error("cannot read cache: " + ec.message(), {path.string(), ""});
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(std::string("cannot open for reading: ") + std::strerror(errno), {path.string(), ""});

  // Two reads: the fixed part says how long the whole header is.
  std::string head;
  auto read_up_to = [&](std::size_t n) {
    const std::size_t have = head.size();
    if (n <= have) return;
    head.resize(n);
    in.read(head.data() + have, static_cast<std::streamsize>(n - have));
    if (in.bad()) throw Error("read error", {path.string(), ""});
    // A file that shrank since file_size() just yields a shorter head, which the decoder reports as truncated.
    head.resize(have + static_cast<std::size_t>(in.gcount()));
  };
  read_up_to(std::min<std::uintmax_t>(file_size, kFixedHeaderSize));
  read_up_to(std::min<std::uintmax_t>(file_size, detail::header_bytes_wanted(head)));
  return detail::decode_header(head, file_size, std::nullopt, path);
}

}  // namespace psa::cache
