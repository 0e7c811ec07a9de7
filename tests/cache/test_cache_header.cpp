// The shared header: layout as documented in docs/formats.md, and every check a reader makes on it.
#include <gtest/gtest.h>

#include <filesystem>

#include "cache_test_util.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cache_file.hpp"
#include "psa/common/cache/cache_header.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/error.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::cache;
using psa::test::contains;
using psa::test::error_of;

namespace {


// A cluster cache of 10 points with a dependency and metadata, for corruption tests.
struct CacheFixture : ::testing::Test {
  psa::test::TempDir dir;
  fs::path frame = psa::test::write_frame(dir / "frame.bin", 10);
  fs::path cache = dir / "frame.clu";
  CacheHeader written;

  void SetUp() override {
    Provenance p = psa::test::provenance_for(frame);
    p.dependency_hash = 0x1122334455667788ull;
    written = write_cluster_cache(cache, psa::test::sample_labels(10), p);
  }
};

}  // namespace

TEST_F(CacheFixture, HeaderRoundTripsEveryField) {
  const CacheHeader h = read_cache_header(cache);
  EXPECT_EQ(h.kind, CacheKind::cluster);
  EXPECT_EQ(h.format_version, kFormatVersion);
  EXPECT_EQ(h.header_size, written.header_size);
  EXPECT_EQ(h.header_size % 8, 0u);
  EXPECT_EQ(h.point_count, 10u);
  EXPECT_EQ(h.record_count, 3u);
  EXPECT_EQ(h.provenance.source, psa::file_identity(frame));
  EXPECT_EQ(h.provenance.params_hash, hash_params("eps: 0.25"));
  ASSERT_TRUE(h.provenance.dependency_hash.has_value());
  EXPECT_EQ(*h.provenance.dependency_hash, 0x1122334455667788ull);
  EXPECT_EQ(h.provenance.tool_version, default_tool_version());
  EXPECT_EQ(h.provenance.metadata_json, R"({"tool":"test","params":"eps: 0.25"})");
  EXPECT_EQ(h.payload_size, written.payload_size);
  EXPECT_EQ(h.payload_checksum, written.payload_checksum);
  EXPECT_EQ(h.header_checksum, written.header_checksum);
  EXPECT_EQ(fs::file_size(cache), h.header_size + h.payload_size);
}

TEST_F(CacheFixture, LayoutMatchesDocumentedOffsets) {
  const std::string bytes = psa::test::read_bytes(cache);
  EXPECT_EQ(bytes.substr(0, 8), "PSACLU01");
  EXPECT_EQ(psa::test::read_u32_at(cache, 8), 1u);                    // format version
  EXPECT_EQ(psa::test::read_u32_at(cache, 12), written.header_size);  // header size
  EXPECT_EQ(psa::test::read_u32_at(cache, 16), 10u);                  // point count, low word
  EXPECT_EQ(psa::test::read_u32_at(cache, 24), 3u);                   // record count, low word
  EXPECT_EQ(psa::test::read_u32_at(cache, 32), 160u);                 // source size: 10 points x 16 bytes
  EXPECT_EQ(psa::test::read_u32_at(cache, 56), 0x55667788u);          // dependency hash, low word
  EXPECT_EQ(psa::test::read_u32_at(cache, 64), 1u);                   // flags: has dependency
  const std::uint32_t metadata_size = psa::test::read_u32_at(cache, 68);
  EXPECT_EQ(metadata_size, written.provenance.metadata_json.size());
  EXPECT_EQ(bytes.substr(72, default_tool_version().size()), default_tool_version());
  EXPECT_EQ(bytes.substr(120, metadata_size), written.provenance.metadata_json);
  EXPECT_EQ(written.header_size, (120 + metadata_size + 7) / 8 * 8 + 8);
}

TEST(CacheHeader, BoxMagicAndKindNames) {
  EXPECT_EQ(magic_of(CacheKind::cluster), "PSACLU01");
  EXPECT_EQ(magic_of(CacheKind::box), "PSABOX01");
  EXPECT_NE(magic_of(CacheKind::cluster), magic_of(CacheKind::box));
  EXPECT_EQ(kind_name(CacheKind::box), "box");
  EXPECT_EQ(extension_of(CacheKind::cluster), ".clu");
}

TEST(CacheHeader, ParamsHashDistinguishesTexts) {
  EXPECT_EQ(hash_params("eps: 0.25"), hash_params("eps: 0.25"));
  EXPECT_NE(hash_params("eps: 0.25"), hash_params("eps: 0.3"));
  // Seeded: not the plain content hash of the same text.
  EXPECT_NE(hash_params("eps: 0.25"), psa::hash64("eps: 0.25"));
}

TEST_F(CacheFixture, TruncationAtEveryRegionIsReported) {
  const std::size_t full = fs::file_size(cache);
  const std::string original = psa::test::read_bytes(cache);
  const struct {
    std::size_t size;
    std::string expected;
  } cases[] = {
      {0, "empty file (0 bytes)"},
      {5, "too short for the 8-byte magic"},
      {10, "too short for the format version"},
      {60, "less than the 128-byte minimum header"},
      {written.header_size - 1, "truncated: header says header of"},
      {written.header_size, "truncated: header says payload of " + std::to_string(written.payload_size) +
                                " bytes, file has 0 after the"},
      {written.header_size + 7, "file has 7 after the"},
      {full - 1, "truncated: header says payload of"},
  };
  for (const auto& c : cases) {
    psa::test::write_bytes(cache, original.substr(0, c.size));
    SCOPED_TRACE("truncated to " + std::to_string(c.size) + " bytes");
    const std::string header_error = error_of([&] { read_cache_header(cache); });
    EXPECT_TRUE(contains(header_error, c.expected)) << header_error;
    const std::string full_error = error_of([&] { read_cluster_cache(cache); });
    EXPECT_TRUE(contains(full_error, c.expected)) << full_error;
    EXPECT_TRUE(contains(full_error, cache.string())) << "message names the file: " << full_error;
  }
}

TEST_F(CacheFixture, TrailingBytesAreReported) {
  psa::test::write_bytes(cache, psa::test::read_bytes(cache) + "xx");
  EXPECT_TRUE(contains(error_of([&] { read_cluster_cache(cache); }), "trailing data"));
}

TEST_F(CacheFixture, BadMagicShowsWhatWasFound) {
  psa::test::overwrite_bytes(cache, 0, std::string("NOT\x01" "CACH", 8));
  EXPECT_TRUE(contains(error_of([&] { read_cluster_cache(cache); }),
                       "bad magic (expected PSACLU01, found NOT\\x01CACH)"));
  EXPECT_TRUE(contains(error_of([&] { read_cache_header(cache); }), "expected PSACLU01 or PSABOX01"));
}

TEST_F(CacheFixture, WrongKindIsNamed) {
  const std::string e = error_of([&] { read_box_cache(cache); });
  EXPECT_TRUE(contains(e, "wrong cache kind: expected a box cache (PSABOX01), found a cluster cache (PSACLU01)")) << e;
}

TEST_F(CacheFixture, UnsupportedVersionIsNamed) {
  psa::test::overwrite_u32(cache, 8, 7);
  const std::string e = error_of([&] { read_cluster_cache(cache); });
  EXPECT_TRUE(contains(e, "unsupported format version 7 (this build reads 1)")) << e;
}

TEST_F(CacheFixture, HeaderChecksumCatchesFieldAndMetadataFlips) {
  const std::string original = psa::test::read_bytes(cache);
  for (std::size_t offset : {std::size_t{16}, std::size_t{48}, std::size_t{104}, std::size_t{125}}) {
    psa::test::write_bytes(cache, original);
    psa::test::flip_byte(cache, offset);
    SCOPED_TRACE("flipped byte " + std::to_string(offset));
    const std::string e = error_of([&] { read_cluster_cache(cache); });
    EXPECT_TRUE(contains(e, "header checksum mismatch (stored " + psa::to_hex(written.header_checksum))) << e;
  }
}

TEST_F(CacheFixture, PayloadChecksumCatchesAFlippedByte) {
  psa::test::flip_byte(cache, written.header_size + 40);
  const std::string e = error_of([&] { read_cluster_cache(cache); });
  EXPECT_TRUE(contains(e, "payload checksum mismatch (stored " + psa::to_hex(written.payload_checksum) + ", computed "))
      << e;
  // The header alone is intact: a header-only read does not look at the payload.
  EXPECT_NO_THROW(read_cache_header(cache));
}

TEST_F(CacheFixture, InconsistentHeaderSizeIsReportedBeforeChecksum) {
  psa::test::overwrite_u32(cache, 12, written.header_size + 8);
  EXPECT_TRUE(contains(error_of([&] { read_cluster_cache(cache); }), "corrupt header: header size"));
  psa::test::overwrite_u32(cache, 12, written.header_size);
  psa::test::overwrite_u32(cache, 68, 1u << 30);
  EXPECT_TRUE(contains(error_of([&] { read_cluster_cache(cache); }), "metadata size 1073741824 exceeds"));
}

TEST_F(CacheFixture, UnknownFlagsAndOrphanDependencyAreRejected) {
  psa::test::overwrite_u32(cache, 64, 0x5);
  psa::test::reseal(cache);
  EXPECT_TRUE(contains(error_of([&] { read_cluster_cache(cache); }), "unknown header flags"));
  psa::test::overwrite_u32(cache, 64, 0x0);
  psa::test::reseal(cache);
  EXPECT_TRUE(contains(error_of([&] { read_cluster_cache(cache); }), "dependency hash 1122334455667788 set without"));
}

TEST(CacheHeader, OverlongToolVersionIsRejectedAndNothingWritten) {
  psa::test::TempDir d;
  Provenance p;
  p.tool_version = std::string(33, 'v');
  const std::string e = error_of([&] { write_cluster_cache(d / "x.clu", std::vector<std::int32_t>{0}, p); });
  EXPECT_TRUE(contains(e, "holds at most 32")) << e;
  EXPECT_TRUE(fs::is_empty(d.path()));
}

TEST(CacheHeader, RawPayloadRoundTripsAndEmptyMetadataIsAllowed) {
  psa::test::TempDir d;
  Provenance p;
  p.metadata_json.clear();
  p.tool_version = "custom 9";
  const std::string payload("\x00\x01\x02 payload", 11);
  const CacheHeader w = write_cache_file(d / "raw.box", CacheKind::box, 42, 0, p, payload);
  EXPECT_EQ(w.header_size, 128u);
  const RawCache r = read_cache_file(d / "raw.box");
  EXPECT_EQ(r.header.kind, CacheKind::box);
  EXPECT_EQ(r.payload, payload);
  EXPECT_EQ(r.header.provenance.tool_version, "custom 9");
  EXPECT_FALSE(r.header.provenance.dependency_hash.has_value());
  EXPECT_EQ(content_id(r.header), w.header_checksum);
}

TEST(CacheHeader, MissingFileNamesIt) {
  const std::string e = error_of([] { read_cache_header("/nonexistent/dir/a.clu"); });
  EXPECT_TRUE(contains(e, "/nonexistent/dir/a.clu")) << e;
}
