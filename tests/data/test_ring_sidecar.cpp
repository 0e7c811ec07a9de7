#include <gtest/gtest.h>

#include "data_test_helpers.hpp"
#include "psa/data/ring_sidecar.hpp"
#include "test_support.hpp"

namespace {
using psa::test::TempDir;

// An organised scan of `rows` x `columns`, every point returning except those listed in `no_return`.
psa::PointCloud organised(std::size_t rows, std::size_t columns, const std::vector<std::size_t>& no_return) {
  psa::PointCloud c = psa::test::numbered_cloud(rows * columns);
  c.ring.resize(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) c.ring[i] = static_cast<std::uint16_t>(i / columns);
  for (std::size_t i : no_return) {
    c.x[i] = c.y[i] = c.z[i] = 0.0f;
    c.ring[i] = 0;
  }
  return c;
}

TEST(RingSidecar, PathAndRoundTrip) {
  TempDir tmp;
  EXPECT_EQ(psa::data::ring_sidecar_path("a/ouster.bin"), std::filesystem::path("a/ouster.bin.ring.u16"));
  const std::vector<std::uint16_t> rings = {0, 1, 127, 65535};
  psa::data::write_ring_sidecar(tmp / "r.u16", rings);
  EXPECT_EQ(psa::data::read_ring_sidecar(tmp / "r.u16", 4), rings);
}

TEST(RingSidecar, CountMismatchAndTruncation) {
  TempDir tmp;
  psa::data::write_ring_sidecar(tmp / "r.u16", {1, 2, 3});
  psa::test::expect_psa_error([&] { psa::data::read_ring_sidecar(tmp / "r.u16", 2); },
                              {"r.u16", "ring has 3 entries, cloud has 2 points"});
  psa::test::write_bytes(tmp / "odd.u16", "abc");
  psa::test::expect_psa_error([&] { psa::data::read_ring_sidecar(tmp / "odd.u16"); }, {"odd.u16", "multiple of 2"});
}

TEST(RingSidecar, DetectsOrganisedScanAndRepairsNoReturnRings) {
  psa::PointCloud c = organised(4, 5, {7, 13, 19});  // no-return pixels in rows 1, 2, 3 claim ring 0
  ASSERT_EQ(psa::data::organised_columns(c), 5u);
  psa::data::rings_from_rows(c, 5);
  EXPECT_EQ(c.ring[7], 1);
  EXPECT_EQ(c.ring[13], 2);
  EXPECT_EQ(c.ring[19], 3);
}

TEST(RingSidecar, RejectsUnorganisedClouds) {
  psa::PointCloud c = organised(4, 5, {});
  c.ring[6] = 3;  // a returning point off its row
  EXPECT_EQ(psa::data::organised_columns(c), 0u);
  psa::PointCloud odd = organised(3, 3, {});
  odd.push_back(1, 1, 1, 0);  // 10 points, 3 rings
  odd.ring.push_back(2);
  EXPECT_EQ(psa::data::organised_columns(odd), 0u);
  EXPECT_EQ(psa::data::organised_columns(psa::test::numbered_cloud(6)), 0u);  // no rings at all
  EXPECT_EQ(psa::data::organised_columns(psa::PointCloud{}), 0u);
  psa::PointCloud one_ring = organised(1, 6, {});
  EXPECT_EQ(psa::data::organised_columns(one_ring), 0u);
  psa::test::expect_psa_error([&] { psa::data::rings_from_rows(odd, 3); }, {"10 points", "3-column"});
  psa::test::expect_psa_error([&] { psa::data::rings_from_rows(odd, 0); }, {"0-column"});
}

}  // namespace
