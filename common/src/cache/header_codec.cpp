#include "header_codec.hpp"

#include <algorithm>
#include <cstdio>

#include "byte_io.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"

namespace psa::cache::detail {
namespace {

constexpr std::size_t kMagicSize = 8;
constexpr std::size_t kHeaderChecksumSize = 8;
// Smallest valid header: the fixed fields, no metadata, the header checksum.
constexpr std::size_t kMinHeaderSize = kFixedHeaderSize + kHeaderChecksumSize;
constexpr std::uint32_t kFlagHasDependency = 1u;
constexpr std::uint32_t kKnownFlags = kFlagHasDependency;

std::size_t round_up_8(std::size_t n) { return (n + 7) / 8 * 8; }

std::size_t header_size_for(std::size_t metadata_size) {
  return round_up_8(kFixedHeaderSize + metadata_size) + kHeaderChecksumSize;
}

[[noreturn]] void fail(const std::string& message, const std::filesystem::path& path) {
  throw Error(message, {path.string(), ""});
}

// Magic bytes as text, with anything unprintable escaped, so a message shows what the file really holds.
std::string printable(std::string_view bytes) {
  std::string out;
  for (unsigned char c : bytes) {
    if (c >= 0x20 && c < 0x7F) {
      out.push_back(static_cast<char>(c));
    } else {
      char buf[5];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out.append(buf);
    }
  }
  return out;
}

std::optional<CacheKind> kind_of_magic(std::string_view magic) {
  for (CacheKind k : {CacheKind::cluster, CacheKind::box})
    if (magic == magic_of(k)) return k;
  return std::nullopt;
}

std::string expected_magic_text(std::optional<CacheKind> expected) {
  if (expected) return std::string(magic_of(*expected));
  return std::string(magic_of(CacheKind::cluster)) + " or " + std::string(magic_of(CacheKind::box));
}

}  // namespace

std::string encode_header(CacheKind kind, std::uint64_t point_count, std::uint64_t record_count,
                          const Provenance& provenance, std::uint64_t payload_size, std::uint64_t payload_checksum,
                          const std::filesystem::path& path, CacheHeader& header) {
  header = CacheHeader{};
  header.kind = kind;
  header.format_version = kFormatVersion;
  header.point_count = point_count;
  header.record_count = record_count;
  header.provenance = provenance;
  if (header.provenance.tool_version.empty()) header.provenance.tool_version = default_tool_version();
  const std::string& version = header.provenance.tool_version;
  if (version.size() > kToolVersionWidth || version.find('\0') != std::string::npos)
    fail("tool version \"" + printable(version) + "\" has " + std::to_string(version.size()) +
             " bytes; the header field holds at most " + std::to_string(kToolVersionWidth) + " without NULs",
         path);
  const std::string& metadata = header.provenance.metadata_json;
  if (metadata.size() > kMaxMetadataSize)
    fail("metadata text has " + std::to_string(metadata.size()) + " bytes, more than the " +
             std::to_string(kMaxMetadataSize) + " a cache header may carry",
         path);
  header.header_size = static_cast<std::uint32_t>(header_size_for(metadata.size()));
  header.payload_size = payload_size;
  header.payload_checksum = payload_checksum;

  std::string out;
  out.reserve(header.header_size);
  ByteWriter w(out);
  w.bytes(magic_of(kind));
  w.u32(header.format_version);
  w.u32(header.header_size);
  w.u64(point_count);
  w.u64(record_count);
  w.u64(provenance.source.size);
  w.u64(provenance.source.hash);
  w.u64(provenance.params_hash);
  w.u64(provenance.dependency_hash.value_or(0));
  w.u32(provenance.dependency_hash ? kFlagHasDependency : 0u);
  w.u32(static_cast<std::uint32_t>(metadata.size()));
  w.padded(version, kToolVersionWidth);
  w.u64(payload_size);
  w.u64(payload_checksum);
  w.bytes(metadata);
  w.zeros(header.header_size - kHeaderChecksumSize - w.size());
  header.header_checksum = hash64(out.data(), out.size());
  w.u64(header.header_checksum);
  return out;
}

std::size_t header_bytes_wanted(std::string_view prefix) {
  if (prefix.size() < 16) return kFixedHeaderSize;
  const std::size_t announced = ByteReader(prefix, 12).u32();
  return std::clamp(announced, kFixedHeaderSize, header_size_for(kMaxMetadataSize));
}

namespace {

// The magic names the cache kind; a kind other than the one expected is refused.
CacheKind check_magic(std::string_view head, std::uint64_t file_size, std::optional<CacheKind> expected,
                      const std::filesystem::path& path) {
  if (file_size == 0) fail("empty file (0 bytes), not a cache", path);
  if (head.size() < kMagicSize)
    fail("truncated: file has " + std::to_string(file_size) + " bytes, too short for the 8-byte magic", path);
  const std::string_view magic = head.substr(0, kMagicSize);
  const std::optional<CacheKind> kind = kind_of_magic(magic);
  if (!kind) fail("bad magic (expected " + expected_magic_text(expected) + ", found " + printable(magic) + ")", path);
  if (expected && *kind != *expected)
    fail("wrong cache kind: expected a " + std::string(kind_name(*expected)) + " cache (" +
             std::string(magic_of(*expected)) + "), found a " + std::string(kind_name(*kind)) + " cache (" +
             std::string(magic) + ")",
         path);
  return *kind;
}

// The fixed fields after the magic whose meaning depends on checks made after the checksum.
struct UncheckedFields {
  std::uint64_t dependency = 0;    // the dependency hash, meaningful only with kFlagHasDependency
  std::uint32_t flags = 0;
  std::uint32_t metadata_size = 0;  // bytes of metadata JSON after the fixed fields
};

// Reads the format version and the fixed fields into h.
UncheckedFields read_fixed_fields(ByteReader& r, std::string_view head, std::uint64_t file_size, CacheHeader& h,
                                  const std::filesystem::path& path) {
  const std::string size_text = std::to_string(file_size);
  if (head.size() < 12)
    fail("truncated: file has " + size_text + " bytes, too short for the format version", path);
  h.format_version = r.u32();
  if (h.format_version != kFormatVersion)
    fail("unsupported format version " + std::to_string(h.format_version) + " (this build reads " +
             std::to_string(kFormatVersion) + ")",
         path);
  if (head.size() < kMinHeaderSize)
    fail("truncated: file has " + size_text + " bytes, less than the " + std::to_string(kMinHeaderSize) +
             "-byte minimum header",
         path);
  UncheckedFields raw;
  h.header_size = r.u32();
  h.point_count = r.u64();
  h.record_count = r.u64();
  h.provenance.source.size = r.u64();
  h.provenance.source.hash = r.u64();
  h.provenance.params_hash = r.u64();
  raw.dependency = r.u64();
  raw.flags = r.u32();
  raw.metadata_size = r.u32();
  h.provenance.tool_version = r.padded(kToolVersionWidth);
  h.payload_size = r.u64();
  h.payload_checksum = r.u64();
  return raw;
}

// The header size locates the header checksum, so it is checked for consistency before the checksum can be; a
// corrupted size or metadata length is reported as such rather than as a checksum error.
void check_header_size_and_checksum(std::string_view head, std::uint64_t file_size, std::uint32_t metadata_size,
                                    CacheHeader& h, const std::filesystem::path& path) {
  if (metadata_size > kMaxMetadataSize)
    fail("corrupt header: metadata size " + std::to_string(metadata_size) + " exceeds the " +
             std::to_string(kMaxMetadataSize) + "-byte limit",
         path);
  const std::size_t expected_header_size = header_size_for(metadata_size);
  if (h.header_size != expected_header_size)
    fail("corrupt header: header size " + std::to_string(h.header_size) + " does not match metadata size " +
             std::to_string(metadata_size) + " (expected " + std::to_string(expected_header_size) + ")",
         path);
  if (file_size < h.header_size || head.size() < h.header_size)
    fail("truncated: header says header of " + std::to_string(h.header_size) + " bytes, file has " +
             std::to_string(file_size),
         path);
  const std::size_t checksum_at = h.header_size - kHeaderChecksumSize;
  h.header_checksum = ByteReader(head, checksum_at).u64();
  const std::uint64_t computed = hash64(head.data(), checksum_at);
  if (computed != h.header_checksum)
    fail("header checksum mismatch (stored " + to_hex(h.header_checksum) + ", computed " + to_hex(computed) + ")",
         path);
}

void apply_flags(const UncheckedFields& raw, CacheHeader& h, const std::filesystem::path& path) {
  if ((raw.flags & ~kKnownFlags) != 0)
    fail("unknown header flags 0x" + to_hex(raw.flags & ~kKnownFlags) + " (this build knows 0x" +
             to_hex(kKnownFlags) + ")",
         path);
  if (raw.flags & kFlagHasDependency) {
    h.provenance.dependency_hash = raw.dependency;
  } else if (raw.dependency != 0) {
    fail("corrupt header: dependency hash " + to_hex(raw.dependency) + " set without its flag", path);
  }
}

// The file holds exactly the header and the payload it announces.
void check_payload_size(std::uint64_t file_size, const CacheHeader& h, const std::filesystem::path& path) {
  const std::uint64_t after_header = file_size - h.header_size;
  if (after_header < h.payload_size)
    fail("truncated: header says payload of " + std::to_string(h.payload_size) + " bytes, file has " +
             std::to_string(after_header) + " after the " + std::to_string(h.header_size) + "-byte header",
         path);
  if (after_header > h.payload_size)
    fail("trailing data: header says payload of " + std::to_string(h.payload_size) + " bytes, file has " +
             std::to_string(after_header) + " after the " + std::to_string(h.header_size) + "-byte header",
         path);
}

}  // namespace

CacheHeader decode_header(std::string_view head, std::uint64_t file_size, std::optional<CacheKind> expected,
                          const std::filesystem::path& path) {
  CacheHeader h;
  h.kind = check_magic(head, file_size, expected, path);
  ByteReader r(head, kMagicSize);
  const UncheckedFields raw = read_fixed_fields(r, head, file_size, h, path);
  check_header_size_and_checksum(head, file_size, raw.metadata_size, h, path);
  apply_flags(raw, h, path);
  h.provenance.metadata_json = std::string(r.bytes(raw.metadata_size));
  check_payload_size(file_size, h, path);
  return h;
}

}  // namespace psa::cache::detail
