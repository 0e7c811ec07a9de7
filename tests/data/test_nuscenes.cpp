#include <gtest/gtest.h>

#include "data_test_helpers.hpp"
#include "psa/data/nuscenes.hpp"
#include "test_support.hpp"

namespace {
using psa::test::TempDir;

TEST(NuscenesPcdBin, RoundTripKeepsRing) {
  TempDir tmp;
  psa::PointCloud c = psa::test::numbered_cloud(40);
  c.ring.resize(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) c.ring[i] = static_cast<std::uint16_t>(i % 32);
  psa::data::write_nuscenes_pcd_bin(tmp / "a.pcd.bin", c);
  EXPECT_EQ(std::filesystem::file_size(tmp / "a.pcd.bin"), 40u * 20u);
  const psa::PointCloud r = psa::data::read_nuscenes_pcd_bin(tmp / "a.pcd.bin");
  psa::test::expect_same_points(c, r);
  EXPECT_EQ(r.ring, c.ring);
}

TEST(NuscenesPcdBin, CloudWithoutRingWritesRingZero) {
  TempDir tmp;
  psa::data::write_nuscenes_pcd_bin(tmp / "a.pcd.bin", psa::test::numbered_cloud(3));
  EXPECT_EQ(psa::data::read_nuscenes_pcd_bin(tmp / "a.pcd.bin").ring, std::vector<std::uint16_t>(3, 0));
}

TEST(NuscenesPcdBin, EmptyAndOnePoint) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "e.pcd.bin", "");
  EXPECT_TRUE(psa::data::read_nuscenes_pcd_bin(tmp / "e.pcd.bin").empty());
  psa::test::write_bytes(tmp / "o.pcd.bin", psa::test::float_bytes({1, 2, 3, 200, 31}));
  const auto r = psa::data::read_nuscenes_pcd_bin(tmp / "o.pcd.bin");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r.intensity[0], 200.0f);
  EXPECT_EQ(r.ring[0], 31);
}

TEST(NuscenesPcdBin, KittiSizedFileIsRejected) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "k.pcd.bin", std::string(16 * 4, '\0'));  // 64 bytes: 4 KITTI points, 3.2 nuScenes
  psa::test::expect_psa_error([&] { psa::data::read_nuscenes_pcd_bin(tmp / "k.pcd.bin"); },
                              {"k.pcd.bin", "64 bytes", "multiple of 20"});
}

TEST(NuscenesPcdBin, BadRingValueIsAnError) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "r.pcd.bin", psa::test::float_bytes({0, 0, 0, 0, 1, 0, 0, 0, 0, 2.5f}));
  psa::test::expect_psa_error([&] { psa::data::read_nuscenes_pcd_bin(tmp / "r.pcd.bin"); },
                              {"r.pcd.bin", "point 1 has ring value 2.5"});
  psa::test::write_bytes(tmp / "n.pcd.bin", psa::test::float_bytes({0, 0, 0, 0, -1}));
  psa::test::expect_psa_error([&] { psa::data::read_nuscenes_pcd_bin(tmp / "n.pcd.bin"); }, {"ring value -1"});
}

TEST(NuscenesLidarseg, RoundTripAndCountCheck) {
  TempDir tmp;
  const std::vector<std::uint8_t> labels = {0, 17, 24, 31, 9};
  psa::data::write_nuscenes_lidarseg(tmp / "t_lidarseg.bin", labels);
  EXPECT_EQ(psa::data::read_nuscenes_lidarseg(tmp / "t_lidarseg.bin", 5), labels);
  psa::test::expect_psa_error([&] { psa::data::read_nuscenes_lidarseg(tmp / "t_lidarseg.bin", 4); },
                              {"t_lidarseg.bin", "labels has 5 entries, cloud has 4 points"});
}

}  // namespace
