// The .i32 export format.
#include <gtest/gtest.h>

#include <filesystem>

#include "cache_test_util.hpp"
#include "psa/common/cache/labels_i32.hpp"
#include "psa/common/error.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::cache;

TEST(LabelsI32, EncodesLittleEndian) {
  EXPECT_EQ(encode_i32(std::vector<std::int32_t>{-2, 1, 0x01020304}),
            std::string("\xfe\xff\xff\xff\x01\x00\x00\x00\x04\x03\x02\x01", 12));
  EXPECT_EQ(encode_i32(std::vector<std::int32_t>{}), "");
}

TEST(LabelsI32, RoundTripsIncludingEmpty) {
  psa::test::TempDir d;
  const std::vector<std::int32_t> values = psa::test::sample_labels(17);
  write_i32_file(d / "a.i32", values);
  EXPECT_EQ(read_i32_file(d / "a.i32", 17), values);
  write_i32_file(d / "empty.i32", std::vector<std::int32_t>{});
  EXPECT_TRUE(read_i32_file(d / "empty.i32", 0).empty());
}

TEST(LabelsI32, RejectsPartialEntriesAndWrongCounts) {
  psa::test::TempDir d;
  psa::test::write_bytes(d / "odd.i32", std::string(10, '\0'));
  std::string e = psa::test::error_of([&] { read_i32_file(d / "odd.i32"); });
  EXPECT_NE(e.find("file size 10 bytes is not a multiple of 4"), std::string::npos) << e;
  write_i32_file(d / "a.i32", std::vector<std::int32_t>{1, 2, 3});
  e = psa::test::error_of([&] { read_i32_file(d / "a.i32", 4); });
  EXPECT_NE(e.find("file has 3 entries, expected 4"), std::string::npos) << e;
}
