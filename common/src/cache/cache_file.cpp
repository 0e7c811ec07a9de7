#include "psa/common/cache/cache_file.hpp"

#include "header_codec.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/stale_temporaries.hpp"

namespace psa::cache {

CacheHeader write_cache_file(const std::filesystem::path& path, CacheKind kind, std::uint64_t point_count,
                             std::uint64_t record_count, const Provenance& provenance, std::string_view payload) {
  CacheHeader header;
  const std::string head = detail::encode_header(kind, point_count, record_count, provenance, payload.size(),
                                                 hash64(payload.data(), payload.size()), path, header);
  remove_stale_temporaries(path);
  AtomicFile out(path);
  out.write(head);
  out.write(payload);
  out.commit();
  return header;
}

RawCache read_cache_file(const std::filesystem::path& path, std::optional<CacheKind> expected) {
  std::string bytes = read_file(path);
  RawCache raw;
  raw.header = detail::decode_header(bytes, bytes.size(), expected, path);
  const std::uint64_t computed = hash64(bytes.data() + raw.header.header_size, raw.header.payload_size);
  if (computed != raw.header.payload_checksum)
    throw Error("payload checksum mismatch (stored " + to_hex(raw.header.payload_checksum) + ", computed " +
                    to_hex(computed) + ")",
                {path.string(), ""});
  bytes.erase(0, raw.header.header_size);
  raw.payload = std::move(bytes);
  return raw;
}

}  // namespace psa::cache
