// Sequence poses: the KITTI poses.txt and calib.txt parsers, the SemanticKITTI convention (camera-frame poses turned
// into LiDAR poses with Tr) against motions worked out by hand, the round trip of a frame through its pose, the
// per-frame lookup with its count check, and the errors.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "expect_error.hpp"
#include "psa/common/error.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/poses.hpp"
#include "test_support.hpp"

namespace psa::data {
namespace {

namespace fs = std::filesystem;

// KITTI's usual Tr: LiDAR x forward, y left, z up -> camera x right, y down, z forward, plus a lever arm.
constexpr const char* kCalib =
    "P0: 718.856 0 607.1928 0 0 718.856 185.2157 0 0 0 1 0\n"
    "Tr: 0 -1 0 -0.02 0 0 -1 -0.07 1 0 0 -0.27\n";

std::string pose_line(const Eigen::Isometry3d& p) {
  std::string out;
  char buffer[64];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      std::snprintf(buffer, sizeof buffer, "%.17g ", c < 3 ? p.linear()(r, c) : p.translation()(r));
      out += buffer;
    }
  out.back() = '\n';
  return out;
}

class SequenceFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("psa_poses_" + std::to_string(::getpid()) + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_ / "sequences" / "00" / "velodyne");
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path seq() const { return root_ / "sequences" / "00"; }
  void scans(int n) const {
    for (int i = 0; i < n; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "%06d.bin", i);
      test::write_bytes(seq() / "velodyne" / name, std::string(16, '\0'));  // one point at the origin
    }
  }
  fs::path root_;
};

TEST(Poses, ParsesRowMajorPosesAndRejectsBadLines) {
  const auto poses = parse_kitti_poses("1 0 0 1.5 0 1 0 -2 0 0 1 0.25\n\n0 -1 0 0 1 0 0 0 0 0 1 0\n", "poses.txt");
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[0].translation(), Eigen::Vector3d(1.5, -2, 0.25));
  EXPECT_EQ((poses[1] * Eigen::Vector3d(1, 0, 0)), Eigen::Vector3d(0, 1, 0));  // 90 degrees about z
  EXPECT_TRUE(parse_kitti_poses("").empty());
  test::expect_psa_error([] { parse_kitti_poses("1 0 0 0 0 1 0 0 0 0 1\n", "p.txt"); }, {"p.txt", "line 1", "11 numbers, expected 12"});
  test::expect_psa_error([] { parse_kitti_poses("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 nan\n", "p.txt"); }, {"line 2", "'nan'"});
  test::expect_psa_error([] { parse_kitti_poses("2 0 0 0 0 1 0 0 0 0 1 0\n", "p.txt"); }, {"line 1", "not a rotation"});
  test::expect_psa_error([] { parse_kitti_poses("-1 0 0 0 0 1 0 0 0 0 1 0\n", "p.txt"); }, {"not a rotation"});  // a reflection
}

TEST(Poses, ReadsTrFromCalib) {
  const Eigen::Isometry3d tr = parse_velo_to_cam(kCalib, "calib.txt");
  EXPECT_EQ(tr * Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-0.02, -0.07, 0.73));  // forward in the LiDAR = +z of the camera
  EXPECT_EQ(parse_velo_to_cam("Tr_velo_to_cam: 1 0 0 0 0 1 0 0 0 0 1 0\n").matrix(), Eigen::Matrix4d::Identity());
  test::expect_psa_error([] { parse_velo_to_cam("P0: 1 0 0 0 0 1 0 0 0 0 1 0\n", "calib.txt"); }, {"calib.txt", "no Tr", "keys: P0"});
  test::expect_psa_error([] { parse_velo_to_cam("Tr: 1 0 0\n", "calib.txt"); }, {"Tr (line 1)", "3 numbers"});
}

// SemanticKITTI's convention worked by hand with Tr = [R | t], R mapping LiDAR (x fwd, y left, z up) to the camera
// (x right, y down, z fwd):
// - camera 0 moved 2 m along its own z (forward), no turn: T = Tr^-1 P Tr has rotation R^T R = I and translation
//   R^T (P's 2 m along camera z) = 2 m along LiDAR x; the lever arm cancels.
// - camera turned by +30 degrees about its y axis (y points down, so the view turns right): the LiDAR turns by -30
//   degrees about z; its own lever arm t then moves it by (R_y - I) applied through R^T.
TEST(Poses, SemanticKittiConventionAgainstHandComputedMotion) {
  const Eigen::Isometry3d tr = parse_velo_to_cam(kCalib);
  Eigen::Isometry3d forward = Eigen::Isometry3d::Identity();
  forward.translation() = Eigen::Vector3d(0, 0, 2);
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  const double a = 30.0 * M_PI / 180.0;
  turn.linear() << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  const auto lidar = camera_poses_to_lidar({Eigen::Isometry3d::Identity(), forward, turn}, tr);
  ASSERT_EQ(lidar.size(), 3u);
  EXPECT_LT((lidar[0].matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  Eigen::Matrix4d expected_forward = Eigen::Matrix4d::Identity();
  expected_forward(0, 3) = 2.0;
  EXPECT_LT((lidar[1].matrix() - expected_forward).cwiseAbs().maxCoeff(), 1e-12);
  // By hand: LiDAR rotation Rz(-30 deg); translation R^T (R_y t - t) with t = (-0.02, -0.07, -0.27):
  // R_y t = (c t_x + s t_z, t_y, -s t_x + c t_z); R^T maps camera (u, v, w) to LiDAR (w, -u, -v).
  const double c = std::cos(a), s = std::sin(a);
  const Eigen::Vector3d t(-0.02, -0.07, -0.27);
  const Eigen::Vector3d diff(c * t.x() + s * t.z() - t.x(), 0.0, -s * t.x() + c * t.z() - t.z());
  Eigen::Matrix4d expected_turn = Eigen::Matrix4d::Identity();
  expected_turn.block<2, 2>(0, 0) << c, s, -s, c;  // Rz(-a)
  expected_turn.block<3, 1>(0, 3) = Eigen::Vector3d(diff.z(), -diff.x(), -diff.y());
  EXPECT_LT((lidar[2].matrix() - expected_turn).cwiseAbs().maxCoeff(), 1e-12) << lidar[2].matrix();
}

TEST(Poses, AFrameMovedByItsPoseAndBackIsUnchanged) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = (Eigen::AngleAxisd(1.234, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX())).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(-310.25, 4712.5, 12.75);  // kilometres from the origin, as late in a long sequence
  // Through the text form, as psa reads it.
  const Eigen::Isometry3d read = parse_kitti_poses(pose_line(pose)).at(0);
  const Eigen::Isometry3d back = read.inverse();
  double worst = 0;
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d p(0.37 * i - 80.0, 0.11 * i - 50.0, 0.003 * i - 2.0);
    worst = std::max(worst, (back * (read * p) - p).norm());
  }
  EXPECT_LT(worst, 1e-9);
}

TEST_F(SequenceFixture, FramesGetTheirSequencesLidarPoses) {
  scans(3);
  Eigen::Isometry3d forward = Eigen::Isometry3d::Identity();
  forward.translation() = Eigen::Vector3d(0, 0, 2);
  test::write_bytes(seq() / "poses.txt", pose_line(Eigen::Isometry3d::Identity()) + pose_line(forward) + pose_line(forward * forward));
  test::write_bytes(seq() / "calib.txt", kCalib);
  const auto frames = discover_frames(root_);
  ASSERT_EQ(frames.size(), 3u);
  const auto poses = frame_poses(frames, true);
  ASSERT_EQ(poses.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(poses[static_cast<std::size_t>(i)]);
    EXPECT_NEAR(poses[static_cast<std::size_t>(i)]->translation().x(), 2.0 * i, 1e-12);
  }
  EXPECT_TRUE(read_sequence_poses(seq()).from_camera);
  // Frames outside a sequence layout have no pose; required makes that an error naming the frame.
  const fs::path loose = root_ / "loose.bin";
  test::write_bytes(loose, std::string(16, '\0'));
  const auto mixed = frame_poses({frame_ref_for_file(loose)}, false);
  EXPECT_FALSE(mixed.at(0));
  test::expect_psa_error([&] { frame_poses({frame_ref_for_file(loose)}, true); }, {"loose.bin", "no pose"});
}

TEST_F(SequenceFixture, CountMismatchAndMissingCalibAreErrors) {
  scans(3);
  test::write_bytes(seq() / "poses.txt", pose_line(Eigen::Isometry3d::Identity()) + pose_line(Eigen::Isometry3d::Identity()));
  test::write_bytes(seq() / "calib.txt", kCalib);
  test::expect_psa_error([&] { read_sequence_poses(seq()); }, {"poses.txt", "has 2 poses, velodyne/ has 3 scans"});
  test::expect_psa_error([&] { frame_poses(discover_frames(root_), false); }, {"has 2 poses, velodyne/ has 3 scans"});
  fs::remove(seq() / "calib.txt");
  test::expect_psa_error([&] { read_sequence_poses(seq()); }, {"calib.txt", "no calib.txt"});
  // psa-synth's LiDAR poses need no calib.txt: its meta.json names the generator.
  test::write_bytes(seq() / "poses.txt", pose_line(Eigen::Isometry3d::Identity()) + pose_line(Eigen::Isometry3d::Identity()) +
                                             pose_line(Eigen::Isometry3d::Identity()));
  test::write_bytes(seq() / "meta.json", R"({"generator": "psa-synth"})");
  EXPECT_FALSE(read_sequence_poses(seq()).from_camera);
  fs::remove(seq() / "poses.txt");
  test::expect_psa_error([&] { read_sequence_poses(seq()); }, {"no poses.txt"});
  EXPECT_FALSE(frame_poses(discover_frames(root_), false).at(0));  // no poses at all: fine unless required
  test::expect_psa_error([&] { frame_poses(discover_frames(root_), true); }, {"no poses.txt"});
}

}  // namespace
}  // namespace psa::data
