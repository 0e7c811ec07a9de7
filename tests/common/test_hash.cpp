#include <gtest/gtest.h>

#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "test_support.hpp"

TEST(Hash, StableKnownValueAndSeed) {
  // XXH3-64 of the empty input with seed 0 is a published constant.
  EXPECT_EQ(psa::hash64("", 0, 0), 0x2D06800538D394C2ULL);
  EXPECT_NE(psa::hash64("abc"), psa::hash64("abd"));
  EXPECT_NE(psa::hash64("abc", 1), psa::hash64("abc", 2));
  EXPECT_EQ(psa::to_hex(0x2D06800538D394C2ULL), "2d06800538d394c2");
}

TEST(Hash, FileIdentityMatchesContent) {
  psa::test::TempDir d;
  std::string big(3 << 20, 'x');  // larger than the 1 MiB read buffer
  big[123456] = 'y';
  psa::test::write_bytes(d / "a", big);
  auto id = psa::file_identity(d / "a");
  EXPECT_EQ(id.size, big.size());
  EXPECT_EQ(id.hash, psa::hash64(big));
  EXPECT_THROW(psa::file_identity(d / "missing"), psa::Error);
}
