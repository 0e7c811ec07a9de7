#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "data_test_helpers.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/npy.hpp"
#include "psa/data/nuscenes.hpp"
#include "psa/data/ring_sidecar.hpp"
#include "psa/data/waymo.hpp"
#include "test_support.hpp"

namespace {
using psa::data::FrameFormat;
using psa::data::FrameRef;
using psa::test::TempDir;

TEST(FrameFormat, NamesParseBothWays) {
  for (const char* name : {"auto", "semantickitti", "kitti", "nuscenes", "waymo", "pcd", "ply"})
    EXPECT_EQ(psa::data::format_name(psa::data::parse_frame_format(name)), name);
  EXPECT_EQ(psa::data::frame_format_choices(), "auto|semantickitti|kitti|nuscenes|waymo|pcd|ply");
  try {
    psa::data::parse_frame_format("las");
    FAIL() << "expected a UsageError";
  } catch (const psa::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("'las'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("auto|semantickitti"), std::string::npos);
  }
}

TEST(FrameFormat, FromFileNameAndStem) {
  EXPECT_EQ(psa::data::format_from_file_name("a/x.pcd.bin"), FrameFormat::nuscenes);
  EXPECT_EQ(psa::data::format_from_file_name("000001.bin"), FrameFormat::kitti);
  EXPECT_EQ(psa::data::format_from_file_name("0000.npy"), FrameFormat::waymo);
  EXPECT_EQ(psa::data::format_from_file_name("a.pcd"), FrameFormat::pcd);
  EXPECT_EQ(psa::data::format_from_file_name("a.ply"), FrameFormat::ply);
  EXPECT_EQ(psa::data::format_from_file_name("a.label"), FrameFormat::automatic);
  EXPECT_EQ(psa::data::frame_stem("d/n015__LIDAR_TOP__1532.pcd.bin"), "n015__LIDAR_TOP__1532");
  EXPECT_EQ(psa::data::frame_stem("d/000001.bin"), "000001");
  EXPECT_TRUE(psa::data::is_point_file_name("x.pcd.bin", FrameFormat::nuscenes));
  EXPECT_FALSE(psa::data::is_point_file_name("x.pcd.bin", FrameFormat::kitti));
  EXPECT_TRUE(psa::data::is_point_file_name("x.bin", FrameFormat::nuscenes));
  EXPECT_FALSE(psa::data::is_point_file_name("x.bin.ring.u16"));
  EXPECT_FALSE(psa::data::is_point_file_name("tok_lidarseg.bin"));  // nuScenes labels, not points
  EXPECT_FALSE(psa::data::is_point_file_name(".hidden.bin"));
  EXPECT_FALSE(psa::data::is_point_file_name("000001.bin.psa-tmp.123.0"));
  EXPECT_FALSE(psa::data::is_point_file_name("a.npy", FrameFormat::pcd));
}

TEST(ReadFrame, SemanticKittiWithLabels) {
  TempDir tmp;
  psa::data::write_kitti_bin(tmp / "000000.bin", psa::test::numbered_cloud(3));
  psa::data::write_semantickitti_labels(tmp / "000000.label",
                                        {psa::data::make_label(40, 0), psa::data::make_label(252, 9), 1});
  FrameRef ref{"00/000000", tmp / "000000.bin", tmp / "000000.label", {}, FrameFormat::automatic};
  EXPECT_EQ(psa::data::resolve_frame_format(ref), FrameFormat::semantickitti);
  const psa::data::Frame f = psa::data::read_frame(ref);
  EXPECT_EQ(f.id, "00/000000");
  EXPECT_EQ(f.format, FrameFormat::semantickitti);
  ASSERT_TRUE(f.has_labels());
  EXPECT_TRUE(f.labels->has_instances);
  EXPECT_EQ(f.labels->semantic, (std::vector<std::uint16_t>{40, 252, 1}));
  EXPECT_EQ(f.labels->instance, (std::vector<std::uint16_t>{0, 9, 0}));
  EXPECT_EQ(f.nonfinite_points, 0u);
}

TEST(ReadFrame, LabelCountMismatchNamesFileAndFrame) {
  TempDir tmp;
  psa::data::write_kitti_bin(tmp / "000007.bin", psa::test::numbered_cloud(4));
  psa::data::write_semantickitti_labels(tmp / "000007.label", std::vector<std::uint32_t>(3, 0));
  const FrameRef ref{"05/000007", tmp / "000007.bin", tmp / "000007.label", {}, FrameFormat::automatic};
  const std::string msg = psa::test::expect_psa_error([&] { psa::data::read_frame(ref); },
                                                      {"000007.label", "labels has 3 entries, cloud has 4 points"});
  EXPECT_NE(msg.find("frame 05/000007"), std::string::npos) << msg;
}

TEST(ReadFrame, KittiWithoutLabels) {
  TempDir tmp;
  psa::data::write_kitti_bin(tmp / "a.bin", psa::test::numbered_cloud(2));
  const auto f = psa::data::read_frame({"a", tmp / "a.bin", {}, {}, FrameFormat::automatic});
  EXPECT_EQ(f.format, FrameFormat::kitti);
  EXPECT_FALSE(f.has_labels());
  EXPECT_EQ(f.cloud.size(), 2u);
}

TEST(ReadFrame, NuscenesWithLidarseg) {
  TempDir tmp;
  psa::PointCloud c = psa::test::numbered_cloud(3);
  c.ring = {0, 5, 31};
  psa::data::write_nuscenes_pcd_bin(tmp / "s.pcd.bin", c);
  psa::data::write_nuscenes_lidarseg(tmp / "tok_lidarseg.bin", {17, 24, 0});
  const auto f = psa::data::read_frame({"s", tmp / "s.pcd.bin", tmp / "tok_lidarseg.bin", {}, FrameFormat::automatic});
  EXPECT_EQ(f.format, FrameFormat::nuscenes);
  EXPECT_EQ(f.cloud.ring, c.ring);
  ASSERT_TRUE(f.has_labels());
  EXPECT_FALSE(f.labels->has_instances);
  EXPECT_EQ(f.labels->semantic, (std::vector<std::uint16_t>{17, 24, 0}));
  EXPECT_EQ(f.labels->instance, (std::vector<std::uint16_t>{0, 0, 0}));
  psa::data::write_nuscenes_lidarseg(tmp / "short_lidarseg.bin", {1, 2});
  psa::test::expect_psa_error(
      [&] {
        psa::data::read_frame({"s", tmp / "s.pcd.bin", tmp / "short_lidarseg.bin", {}, FrameFormat::automatic});
      },
      {"short_lidarseg.bin", "labels has 2 entries, cloud has 3 points"});
}

TEST(ReadFrame, WaymoWithLabelNpy) {
  TempDir tmp;
  psa::data::WaymoPoints w;
  w.cloud = psa::test::numbered_cloud(2);
  psa::data::write_waymo_npy(tmp / "0001.npy", w);
  psa::data::write_npy(tmp / "0001_labels.npy", psa::data::make_npy(std::vector<std::int32_t>{18, 1}, {2}));
  const auto f =
      psa::data::read_frame({"x/0001", tmp / "0001.npy", tmp / "0001_labels.npy", {}, FrameFormat::automatic});
  EXPECT_EQ(f.format, FrameFormat::waymo);
  ASSERT_TRUE(f.has_labels());
  EXPECT_EQ(f.labels->semantic, (std::vector<std::uint16_t>{18, 1}));
}

TEST(ReadFrame, RingSideFileWithRowRepair) {
  TempDir tmp;
  psa::PointCloud c = psa::test::numbered_cloud(6);  // 3 rings x 2 columns
  c.x[3] = c.y[3] = c.z[3] = 0.0f;                   // a no-return pixel in row 1
  psa::data::write_kitti_bin(tmp / "o.bin", c);
  psa::data::write_ring_sidecar(tmp / "o.bin.ring.u16", {0, 0, 1, 0, 2, 2});
  const FrameRef ref{"o", tmp / "o.bin", {}, tmp / "o.bin.ring.u16", FrameFormat::automatic};
  EXPECT_EQ(psa::data::read_frame(ref).cloud.ring, (std::vector<std::uint16_t>{0, 0, 1, 1, 2, 2}));
  psa::data::ReadFrameParams keep;
  keep.rings_from_rows = false;
  EXPECT_EQ(psa::data::read_frame(ref, keep).cloud.ring, (std::vector<std::uint16_t>{0, 0, 1, 0, 2, 2}));
  psa::data::write_ring_sidecar(tmp / "short.u16", {0, 1});
  psa::test::expect_psa_error(
      [&] {
        psa::data::read_frame({"o", tmp / "o.bin", {}, tmp / "short.u16", FrameFormat::automatic});
      },
      {"short.u16", "ring has 2 entries, cloud has 6 points"});
}

TEST(ReadFrame, NonFinitePointsAreCountedOrRejected) {
  TempDir tmp;
  psa::PointCloud c = psa::test::numbered_cloud(5);
  c.z[1] = std::numeric_limits<float>::quiet_NaN();
  c.intensity[3] = std::numeric_limits<float>::infinity();
  psa::data::write_kitti_bin(tmp / "n.bin", c);
  const FrameRef ref{"n", tmp / "n.bin", {}, {}, FrameFormat::kitti};
  const auto f = psa::data::read_frame(ref);
  EXPECT_EQ(f.cloud.size(), 5u);
  EXPECT_EQ(f.nonfinite_points, 2u);
  EXPECT_TRUE(std::isnan(f.cloud.z[1]));
  psa::data::ReadFrameParams strict;
  strict.nonfinite = psa::data::NonFinitePolicy::reject;
  psa::test::expect_psa_error([&] { psa::data::read_frame(ref, strict); },
                              {"n.bin", "frame n", "2 of 5 points have NaN/Inf", "first: point 1"});
}

TEST(ReadFrame, EmptyAndOnePointFrames) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "e.bin", "");
  psa::test::write_bytes(tmp / "e.label", "");
  const auto e = psa::data::read_frame({"e", tmp / "e.bin", tmp / "e.label", {}, FrameFormat::automatic});
  EXPECT_TRUE(e.cloud.empty());
  ASSERT_TRUE(e.has_labels());
  EXPECT_EQ(e.labels->size(), 0u);
  psa::data::write_kitti_bin(tmp / "o.bin", psa::test::numbered_cloud(1));
  psa::data::write_semantickitti_labels(tmp / "o.label", {psa::data::make_label(10, 3)});
  const auto o = psa::data::read_frame({"o", tmp / "o.bin", tmp / "o.label", {}, FrameFormat::automatic});
  ASSERT_EQ(o.cloud.size(), 1u);
  EXPECT_EQ(o.labels->semantic[0], 10);
  EXPECT_EQ(o.labels->instance[0], 3);
}

TEST(ReadFrame, ExplicitFormatOverridesTheName) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "x.bin", psa::test::float_bytes({1, 2, 3, 4, 7}));  // one nuScenes point
  EXPECT_EQ(psa::data::read_frame({"x", tmp / "x.bin", {}, {}, FrameFormat::nuscenes}).cloud.ring,
            std::vector<std::uint16_t>{7});
  psa::test::expect_psa_error(
      [&] {
        psa::data::read_frame({"x", tmp / "x.bin", {}, {}, FrameFormat::kitti});
      },
      {"x.bin", "frame x", "20 bytes", "multiple of 16"});
}

TEST(ReadFrame, UnknownExtensionAndMissingPcl) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "a.las", "xx");
  psa::test::expect_psa_error(
      [&] {
        psa::data::read_frame({"a", tmp / "a.las", {}, {}, FrameFormat::automatic});
      },
      {"a.las", "cannot tell the format"});
  // This test binary links psa_data only, so PCD support is absent and must say how to get it.
  psa::test::write_bytes(tmp / "a.pcd", "xx");
  psa::test::expect_psa_error(
      [&] {
        psa::data::read_frame({"a", tmp / "a.pcd", {}, {}, FrameFormat::automatic});
      },
      {"a.pcd", "psa_data_pcl"});
}

}  // namespace
