// End-to-end tests of psa-view: PNGs that decode, with the expected size and colours, for one frame or
// several; errors for bad arguments and missing caches.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "boxes_test_data.hpp"
#include "psa/common/atomic_file.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::tool;

namespace {

struct ViewData {
  psa::test::TempDir dir;
  fs::path root = dir / "ds", clusters = dir / "clusters", boxes = dir / "boxes";
  explicit ViewData(int frames) {
    psa::test::make_box_dataset(root, clusters, frames);
    const auto r = run_command(tool("psa-fitboxes") + " " + root.string() + " -q --clusters " + clusters.string() +
                               " --out " + boxes.string());
    EXPECT_EQ(r.exit_code, 0) << r.err;
  }
  std::string view(const std::string& args) const { return tool("psa-view") + " " + root.string() + " -q " + args; }
};

cv::Mat decode(const fs::path& p) {
  const std::string bytes = psa::read_file(p);
  return cv::imdecode(std::vector<std::uint8_t>(bytes.begin(), bytes.end()), cv::IMREAD_COLOR);
}

}  // namespace

TEST(PsaView, WritesAPngOfTheExpectedSize) {
  ViewData d(1);
  const fs::path png = d.dir / "view.png";
  auto r = run_command(d.view("--clusters " + d.clusters.string() + " --boxes " + d.boxes.string() +
                              " --range 20 --resolution 8 --point-radius 0 --out " + png.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const cv::Mat img = decode(png);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 320);
  EXPECT_EQ(img.rows, 320);
  // The ground point at (x, y) = (-10, -10) lands at column (20 + 10) * 8, row (20 + 10) * 8: grey.
  const cv::Vec3b ground = img.at<cv::Vec3b>(240, 240);
  EXPECT_EQ(ground, cv::Vec3b(110, 110, 110));
  // Cluster points are coloured (not grey) and at least one box outline is drawn in red (rejected blob).
  std::size_t coloured = 0, red = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (p[0] != p[1] || p[1] != p[2]) ++coloured;
      if (p[2] > 200 && p[0] < 80 && p[1] < 80) ++red;
    }
  EXPECT_GT(coloured, 500u);
  EXPECT_GT(red, 20u);
  // Without caches every point is noise: nothing but greys and the white text.
  r = run_command(d.view("--range 10 --out " + (d.dir / "plain.png").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(decode(d.dir / "plain.png").cols, 200);
}

TEST(PsaView, OnePngPerFrameIntoAFolder) {
  ViewData d(3);
  auto r = run_command(d.view("--clusters " + d.clusters.string() + " --boxes " + d.boxes.string() + " --out " +
                              (d.dir / "pngs").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (int f = 0; f < 3; ++f) {
    const fs::path p = d.dir / "pngs/00" / (psa::test::frame_name(f) + ".png");
    ASSERT_TRUE(fs::exists(p)) << p;
    EXPECT_EQ(decode(p).cols, 800);  // default: 40 m at 10 px/m
  }
  r = run_command(d.view("--frame 00/000001 --clusters " + d.clusters.string() + " --out " +
                         (d.dir / "one.png").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(d.dir / "one.png"));
}

TEST(PsaView, Errors) {
  ViewData d(2);
  auto r = run_command(d.view("--out " + (d.dir / "x.png").string()));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("2 frames"), std::string::npos) << r.err;
  r = run_command(d.view("--frame 00/000000 --range -3 --out " + (d.dir / "x.png").string()));
  EXPECT_EQ(r.exit_code, 2);
  r = run_command(d.view("--frame 00/000009 --out " + (d.dir / "x.png").string()));
  EXPECT_EQ(r.exit_code, 2);
  r = run_command(d.view("--frame 00/000000 --clusters " + (d.dir / "nowhere").string() + " --out " +
                         (d.dir / "x.png").string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("nowhere"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d.dir / "x.png"));
}

// The KITTI object layout: label_2 boxes (through calib) drawn over the real frame, white, where the pedestrian is.
TEST(PsaView, DrawsKittiLabelBoxesOfTheRealFrame) {
  PSA_REQUIRE_REAL_FRAME(velodyne, "kitti_object/training/velodyne/000000.bin");
  const fs::path training = velodyne.parent_path().parent_path();
  psa::test::TempDir dir;
  // 24 m wide at 40 px/m around (8, 0): the pedestrian's box (centre about (8.7, -1.8) in the LiDAR frame).
  const std::string args = " -q --frame 000000 --range 12 --resolution 40 --centre 8,0 --point-radius 0 --out ";
  auto r = run_command(tool("psa-view") + " " + training.string() + args + (dir / "gt.png").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_command(tool("psa-view") + " " + training.string() + args + (dir / "none.png").string() + " --gt none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const cv::Mat gt = decode(dir / "gt.png"), none = decode(dir / "none.png");
  ASSERT_FALSE(gt.empty());
  // White (anti-aliased) outline pixels that the image without GT lacks, all near the pedestrian: +x is up, +y left.
  const auto is_white = [](const cv::Vec3b& p) { return p[0] > 200 && p[1] > 200 && p[2] > 200; };
  std::size_t added = 0, far = 0;
  for (int y = 60; y < gt.rows; ++y)  // below the caption
    for (int x = 0; x < gt.cols; ++x)
      if (is_white(gt.at<cv::Vec3b>(y, x)) && !is_white(none.at<cv::Vec3b>(y, x))) {
        ++added;
        const double ahead = 8 + (gt.rows / 2.0 - y) / 40.0, left = (gt.cols / 2.0 - x) / 40.0;
        if (std::hypot(ahead - 8.7, left + 1.8) > 1.5) ++far;
      }
  EXPECT_GT(added, 50u);
  EXPECT_EQ(far, 0u);
}
