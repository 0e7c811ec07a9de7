// psa-plot-log's pieces: reading a training log into columns (torn and malformed lines, late keys) and line plots
// (size, colours drawn, NaN gaps, mismatched series, bad parameters).
#include <gtest/gtest.h>

#include <cmath>

#include "psa/common/error.hpp"
#include "psa/viz/plot/line_plot.hpp"
#include "psa/viz/plot/training_log.hpp"
#include "test_support.hpp"

namespace psa::viz {
namespace {

TEST(TrainingLog, ReadsNumericColumnsAndSkipsATornLine) {
  test::TempDir tmp;
  test::write_bytes(tmp / "log.jsonl",
                    "{\"step\":1,\"loss\":3.0,\"method\":\"sc\"}\n{\"step\":2,\"loss\":2.0,\"loss_box\":0.5}\n\n{\"step\":3,\"loss\":1.");
  const TrainingLog log = read_training_log(tmp / "log.jsonl");
  ASSERT_EQ(log.rows(), 2u);
  EXPECT_EQ(log.step, (std::vector<double>{1, 2}));
  EXPECT_EQ(log.columns.at("loss"), (std::vector<double>{3, 2}));
  ASSERT_EQ(log.columns.at("loss_box").size(), 2u);
  EXPECT_TRUE(std::isnan(log.columns.at("loss_box")[0]));  // first seen in row 2
  EXPECT_FALSE(log.has("method"));                          // not numeric
  EXPECT_EQ(log.keys(), (std::vector<std::string>{"loss", "loss_box"}));
}

TEST(TrainingLog, MalformedLinesAndMissingFilesAreErrors) {
  test::TempDir tmp;
  test::write_bytes(tmp / "bad.jsonl", "{\"step\":1}\n[1, 2]\n");
  EXPECT_THROW(read_training_log(tmp / "bad.jsonl"), Error);
  test::write_bytes(tmp / "bad2.jsonl", "garbage\n{\"step\":1}\n");
  try {
    read_training_log(tmp / "bad2.jsonl");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_training_log(tmp / "absent.jsonl"), Error);
  test::write_bytes(tmp / "empty.jsonl", "");
  EXPECT_EQ(read_training_log(tmp / "empty.jsonl").rows(), 0u);
}

// Pixels of `image` that are neither white nor grey (the series colours are saturated).
int coloured_pixels(const Image& image) {
  int n = 0;
  for (std::size_t i = 0; i + 2 < image.bgr.size(); i += 3) {
    const int b = image.bgr[i], g = image.bgr[i + 1], r = image.bgr[i + 2];
    if (std::max({b, g, r}) - std::min({b, g, r}) > 60) ++n;
  }
  return n;
}

TEST(LinePlot, DrawsSeriesWithGapsAtNonFiniteValues) {
  LinePlotParams params;
  params.width = 400;
  params.height = 300;
  params.title = "loss";
  const Image empty = render_line_plot({}, params);
  EXPECT_EQ(empty.width, 400);
  EXPECT_EQ(empty.height, 300);
  EXPECT_EQ(empty.bgr.size(), 400u * 300u * 3u);
  EXPECT_EQ(coloured_pixels(empty), 0);
  const Image one = render_line_plot({{"loss", {1, 2, 3, 4}, {4, 3, 2, 1}}}, params);
  const Image gap = render_line_plot({{"loss", {1, 2, 3, 4}, {4, NAN, INFINITY, 1}}}, params);
  EXPECT_GT(coloured_pixels(one), 200);
  EXPECT_LT(coloured_pixels(gap), coloured_pixels(one));  // the broken segments are not drawn
  params.log_y = true;
  EXPECT_GT(coloured_pixels(render_line_plot({{"lr", {1, 2, 3}, {0.1, 0.01, -1}}}, params)), 0);
  EXPECT_EQ(encode_png(one).substr(1, 3), "PNG");
}

TEST(LinePlot, RejectsMismatchedSeriesAndBadParameters) {
  EXPECT_THROW(render_line_plot({{"loss", {1, 2}, {1}}}, {}), Error);
  LinePlotParams p;
  p.width = 10;
  EXPECT_THROW(render_line_plot({}, p), UsageError);
  p = {};
  p.smoothing = 1;
  EXPECT_THROW(render_line_plot({}, p), UsageError);
}

TEST(LinePlot, SmoothingIsAnExponentialMovingAverage) {
  const LineSeries s{"loss", {1, 2, 3, 4}, {4, NAN, 0, 2}};
  const LineSeries m = smooth_series(s, 0.5);
  EXPECT_DOUBLE_EQ(m.y[0], 4);
  EXPECT_TRUE(std::isnan(m.y[1]));
  EXPECT_DOUBLE_EQ(m.y[2], 2);
  EXPECT_DOUBLE_EQ(m.y[3], 2);
  EXPECT_EQ(smooth_series(s, 0).y[3], 2);
}

}  // namespace
}  // namespace psa::viz
