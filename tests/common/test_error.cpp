#include <gtest/gtest.h>

#include "psa/common/error.hpp"

TEST(Error, FormatsFileAndFrame) {
  psa::Error e("bad size", {"a/b.bin", "00/000001"});
  EXPECT_STREQ(e.what(), "a/b.bin (frame 00/000001): bad size");
  EXPECT_EQ(e.message(), "bad size");
}

TEST(Error, FrameOnlyAndNoContext) {
  EXPECT_STREQ(psa::Error("x", {"", "f1"}).what(), "frame f1: x");
  EXPECT_STREQ(psa::Error("x").what(), "x");
}

TEST(Error, WithContextFillsOnlyMissingFields) {
  psa::Error inner("truncated", {"labels.label", ""});
  psa::Error outer = inner.with_context({"other.bin", "07/000042"});
  EXPECT_EQ(outer.context().file, "labels.label");
  EXPECT_EQ(outer.context().frame, "07/000042");
  EXPECT_STREQ(outer.what(), "labels.label (frame 07/000042): truncated");
}
