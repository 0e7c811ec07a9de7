#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/viz/seg/seg_plots.hpp"
#include "test_support.hpp"

namespace vs = psa::viz::seg;
using psa::test::run_command;
using psa::test::tool;

namespace {

const char* kMetrics = R"({"classes": ["unlabeled", "car", "road"], "ignore_class": 0, "points": 10, "miou": 0.5,
  "accuracy": 0.8, "iou": [null, 0.25, 0.75], "matrix": [[0, 0, 0], [0, 2, 2], [0, 0, 6]]})";

// Width and height from a PNG's IHDR chunk.
std::pair<int, int> png_size(const std::string& png) {
  EXPECT_GE(png.size(), 24u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned char>(png[at]) << 24) | (static_cast<unsigned char>(png[at + 1]) << 16) |
           (static_cast<unsigned char>(png[at + 2]) << 8) | static_cast<unsigned char>(png[at + 3]);
  };
  return {be32(16), be32(20)};
}

psa::PointCloud ring_cloud(int n) {
  psa::PointCloud cloud;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    cloud.push_back(static_cast<float>(10 * std::cos(a)), static_cast<float>(10 * std::sin(a)), -1.5f, 0.3f);
  }
  return cloud;
}

}  // namespace

TEST(PlotSeg, ParsesMetricsJson) {
  const vs::ConfusionData d = vs::parse_confusion_json(kMetrics, "m.json");
  ASSERT_EQ(d.classes.size(), 3u);
  EXPECT_EQ(d.ignore_class, 0);
  EXPECT_TRUE(std::isnan(d.iou[0]));
  EXPECT_DOUBLE_EQ(d.iou[2], 0.75);
  EXPECT_EQ(d.matrix[1][2], 2u);
  EXPECT_DOUBLE_EQ(d.miou, 0.5);
}

TEST(PlotSeg, RejectsMalformedMetrics) {
  EXPECT_THROW(vs::parse_confusion_json("{", "m.json"), psa::Error);
  EXPECT_THROW(vs::parse_confusion_json(R"({"classes": ["a"]})", "m.json"), psa::Error);
  try {
    vs::parse_confusion_json(R"({"classes": ["a", "b"], "iou": [1, 1], "miou": 1, "matrix": [[1, 0], [0]]})", "bad.json");
    FAIL() << "ragged matrix accepted";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("row 1 has 1 entries, expected 2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos) << e.what();
  }
  EXPECT_THROW(vs::parse_confusion_json(R"({"classes": [], "iou": [], "miou": null, "matrix": []})", "m.json"), psa::Error);
}

// The heat map's cells follow the row shares: car's row is half car, half road.
TEST(PlotSeg, ConfusionImageCellsFollowRowShares) {
  const vs::ConfusionData d = vs::parse_confusion_json(kMetrics, "m.json");
  vs::ConfusionPlotParams p;
  p.cell_px = 30;
  const psa::viz::Image img = vs::render_confusion(d, p);
  ASSERT_GT(img.width, 0);
  // Cell (road, road) is a full share (bright), (road, car) an empty one (dark blue); sample cell centres.
  const int label_w = 150, top = 190;
  auto pixel = [&](int row, int col) {
    const int x = label_w + col * p.cell_px + 3, y = top + row * p.cell_px + 3;  // away from the digits
    const std::size_t at = (static_cast<std::size_t>(y) * static_cast<std::size_t>(img.width) + static_cast<std::size_t>(x)) * 3;
    return std::array<int, 3>{img.bgr[at], img.bgr[at + 1], img.bgr[at + 2]};
  };
  const auto full = pixel(1, 1), empty = pixel(1, 0), half = pixel(0, 0);
  EXPECT_GT(full[2], empty[2] + 100);                            // red channel grows with the share
  EXPECT_GT(half[2], empty[2] + 40);
  EXPECT_LT(half[2], full[2] - 40);
  p.cell_px = 2;
  EXPECT_THROW(vs::render_confusion(d, p), psa::UsageError);
}

TEST(PlotSeg, BevPanelsAndErrors) {
  const psa::PointCloud cloud = ring_cloud(200);
  std::vector<std::uint16_t> gt(200, 1), pred(200, 1);
  for (int i = 0; i < 100; ++i) pred[static_cast<std::size_t>(i)] = 2;
  vs::SegBevParams p;
  p.view.range_m = 15;
  p.view.pixels_per_metre = 10;
  const std::vector<std::string> names{"unlabeled", "car", "road"};
  const psa::viz::Image img = vs::render_seg_bev(cloud, gt, pred, names, 0, p);
  EXPECT_EQ(img.height, 300);
  EXPECT_EQ(img.width, 3 * 300 + p.legend_width_px);
  // The error panel holds both green (correct) and red (wrong) pixels.
  int green = 0, red = 0;
  for (int y = 30; y < img.height; ++y)
    for (int x = 600; x < 900; ++x) {
      const std::size_t at = (static_cast<std::size_t>(y) * static_cast<std::size_t>(img.width) + static_cast<std::size_t>(x)) * 3;
      if (img.bgr[at + 1] == 200 && img.bgr[at + 2] == 60) ++green;
      if (img.bgr[at + 2] == 230 && img.bgr[at + 1] == 40) ++red;
    }
  EXPECT_GT(green, 50);
  EXPECT_GT(red, 50);
  pred.pop_back();
  EXPECT_THROW(vs::render_seg_bev(cloud, gt, pred, names, 0, p), psa::Error);
  pred.push_back(3);  // outside the 3 classes
  EXPECT_THROW(vs::render_seg_bev(cloud, gt, pred, names, 0, p), psa::Error);
  // Empty cloud: an empty picture, no error.
  EXPECT_EQ(vs::render_seg_bev(psa::PointCloud{}, {}, {}, names, 0, p).height, 300);
}

TEST(PlotSegCli, ConfusionAndBev) {
  psa::test::TempDir dir;
  psa::write_file_atomic(dir / "metrics.json", std::string(kMetrics));
  auto r = run_command(tool("psa-plot-seg") + " -q --confusion " + (dir / "metrics.json").string() + " --out " + (dir / "cm.png").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(png_size(psa::read_file(dir / "cm.png")).first, 100);

  // A 3-point KITTI frame, its labels (car, road, unlabeled) and a prediction (car, car, road).
  const float pts[] = {1, 0, -1, 0.5f, 2, 1, -1, 0.5f, -3, 2, -1, 0.5f};
  psa::test::write_bytes(dir / "f.bin", std::string(reinterpret_cast<const char*>(pts), sizeof pts));
  const std::uint32_t gt[] = {10, 40, 0}, pred[] = {10, 10, 40};
  psa::test::write_bytes(dir / "f.label", std::string(reinterpret_cast<const char*>(gt), sizeof gt));
  psa::test::write_bytes(dir / "p.label", std::string(reinterpret_cast<const char*>(pred), sizeof pred));
  r = run_command(tool("psa-plot-seg") + " -q --points " + (dir / "f.bin").string() + " --labels " + (dir / "f.label").string() +
                  " --predictions " + (dir / "p.label").string() + " --range 10 --out " + (dir / "bev.png").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(png_size(psa::read_file(dir / "bev.png")), (std::pair<int, int>{3 * 200 + 170, 200}));

  // Usage: both modes, neither, an incomplete BEV; runtime: a prediction file of the wrong length.
  EXPECT_EQ(run_command(tool("psa-plot-seg") + " --out x.png").exit_code, 2);
  EXPECT_EQ(run_command(tool("psa-plot-seg") + " --confusion a.json --points f.bin --out x.png").exit_code, 2);
  EXPECT_EQ(run_command(tool("psa-plot-seg") + " --points f.bin --out x.png").exit_code, 2);
  psa::test::write_bytes(dir / "short.label", std::string(reinterpret_cast<const char*>(pred), 8));
  r = run_command(tool("psa-plot-seg") + " -q --points " + (dir / "f.bin").string() + " --labels " + (dir / "f.label").string() +
                  " --predictions " + (dir / "short.label").string() + " --out " + (dir / "bad.png").string());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.png"));
}
