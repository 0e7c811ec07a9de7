#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "data_test_helpers.hpp"
#include "psa/data/kitti.hpp"
#include "test_support.hpp"

namespace {
using psa::test::TempDir;

TEST(KittiBin, RoundTripKeepsEveryChannel) {
  TempDir tmp;
  const psa::PointCloud c = psa::test::numbered_cloud(37);
  psa::data::write_kitti_bin(tmp / "a.bin", c);
  EXPECT_EQ(std::filesystem::file_size(tmp / "a.bin"), 37u * 16u);
  const psa::PointCloud r = psa::data::read_kitti_bin(tmp / "a.bin");
  psa::test::expect_same_points(c, r);
  EXPECT_FALSE(r.has_ring());
}

TEST(KittiBin, EmptyFileIsAZeroPointFrame) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "empty.bin", "");
  EXPECT_TRUE(psa::data::read_kitti_bin(tmp / "empty.bin").empty());
}

TEST(KittiBin, OnePointFrame) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "one.bin", psa::test::float_bytes({1.5f, -2.5f, 3.0f, 0.75f}));
  const psa::PointCloud r = psa::data::read_kitti_bin(tmp / "one.bin");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r.x[0], 1.5f);
  EXPECT_EQ(r.intensity[0], 0.75f);
}

TEST(KittiBin, TruncatedFileNamesSizeAndFile) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "cut.bin", std::string(16 * 3 + 5, '\0'));
  psa::test::expect_psa_error([&] { psa::data::read_kitti_bin(tmp / "cut.bin"); },
                              {"cut.bin", "file size 53 bytes", "multiple of 16"});
}

TEST(KittiBin, MissingFileAndDirectoryAreErrors) {
  TempDir tmp;
  psa::test::expect_psa_error([&] { psa::data::read_kitti_bin(tmp / "nope.bin"); }, {"nope.bin", "does not exist"});
  // std::ifstream opens a directory and reads 0 bytes; that must not pass as an empty frame.
  std::filesystem::create_directory(tmp / "dir.bin");
  psa::test::expect_psa_error([&] { psa::data::read_kitti_bin(tmp / "dir.bin"); }, {"dir.bin", "is a directory"});
}

TEST(KittiBin, NonFiniteValuesAreKept) {
  TempDir tmp;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  psa::test::write_bytes(tmp / "nan.bin", psa::test::float_bytes({nan, 0, 0, 0, 1, 2, 3, 0.5f, 0, -inf, 0, 0}));
  const psa::PointCloud r = psa::data::read_kitti_bin(tmp / "nan.bin");
  ASSERT_EQ(r.size(), 3u);
  EXPECT_TRUE(std::isnan(r.x[0]));
  EXPECT_TRUE(std::isinf(r.y[2]));
  EXPECT_EQ(r.count_nonfinite(), 2u);
}

TEST(SemanticKittiLabels, RoundTripAndPacking) {
  TempDir tmp;
  const std::vector<std::uint32_t> labels = {psa::data::make_label(10, 0), psa::data::make_label(252, 7),
                                             psa::data::make_label(40, 65535)};
  psa::data::write_semantickitti_labels(tmp / "a.label", labels);
  const auto r = psa::data::read_semantickitti_labels(tmp / "a.label", 3);
  EXPECT_EQ(r, labels);
  EXPECT_EQ(psa::data::semantic_of(r[1]), 252);
  EXPECT_EQ(psa::data::instance_of(r[1]), 7);
  EXPECT_EQ(psa::data::instance_of(r[2]), 65535);
}

TEST(SemanticKittiLabels, CountMismatchCarriesBothNumbers) {
  TempDir tmp;
  psa::data::write_semantickitti_labels(tmp / "a.label", std::vector<std::uint32_t>(5, 0));
  psa::test::expect_psa_error([&] { psa::data::read_semantickitti_labels(tmp / "a.label", 6); },
                              {"a.label", "labels has 5 entries, cloud has 6 points"});
}

TEST(SemanticKittiLabels, TruncatedLabelFile) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "a.label", std::string(7, '\0'));
  psa::test::expect_psa_error([&] { psa::data::read_semantickitti_labels(tmp / "a.label"); },
                              {"a.label", "multiple of 4"});
}

}  // namespace
