#include "psa/viz/plot/line_plot.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>

#include "psa/common/error.hpp"

namespace psa::viz {
namespace {

// Colours that stay distinguishable on white (BGR).
constexpr std::array<std::array<int, 3>, 8> kPalette = {{{180, 119, 31}, {14, 127, 255}, {44, 160, 44}, {40, 39, 214},
                                                         {189, 103, 148}, {75, 86, 140}, {194, 119, 227}, {127, 127, 127}}};

// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `count` ticks over `span`.
double tick_step(double span, int count) {
  if (!(span > 0)) return 1;
  const double raw = span / count;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * power) return m * power;
  return 10 * power;
}

std::string tick_text(double v) {
  char text[32];
  if (v != 0 && (std::fabs(v) >= 1e5 || std::fabs(v) < 1e-3)) std::snprintf(text, sizeof text, "%.1e", v);
  else std::snprintf(text, sizeof text, "%.4g", v);
  return text;
}

}  // namespace

void LinePlotParams::validate() const {
  if (width < 200 || height < 150 || width > 8000 || height > 8000)
    throw UsageError("plot size " + std::to_string(width) + "x" + std::to_string(height) + " is outside 200x150 .. 8000x8000");
  if (!(smoothing >= 0 && smoothing < 1)) throw UsageError("smoothing " + std::to_string(smoothing) + " is outside [0, 1)");
}

LineSeries smooth_series(const LineSeries& series, double weight) {
  if (weight <= 0) return series;
  LineSeries out = series;
  double average = std::numeric_limits<double>::quiet_NaN();
  for (double& v : out.y) {
    if (!std::isfinite(v)) continue;
    average = std::isfinite(average) ? weight * average + (1 - weight) * v : v;
    v = average;
  }
  return out;
}

Image render_line_plot(const std::vector<LineSeries>& series, const LinePlotParams& params) {
  params.validate();
  for (const auto& s : series)
    if (s.x.size() != s.y.size())
      throw Error("series '" + s.name + "' has " + std::to_string(s.x.size()) + " x values and " + std::to_string(s.y.size()) + " y values");
  const auto transform = [&](double y) { return params.log_y ? (y > 0 ? std::log10(y) : std::nan("")) : y; };

  double x_lo = INFINITY, x_hi = -INFINITY, y_lo = INFINITY, y_hi = -INFINITY;
  for (const auto& s : series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      const double y = transform(s.y[i]);
      if (!std::isfinite(s.x[i]) || !std::isfinite(y)) continue;
      x_lo = std::min(x_lo, s.x[i]);
      x_hi = std::max(x_hi, s.x[i]);
      y_lo = std::min(y_lo, y);
      y_hi = std::max(y_hi, y);
    }
  if (!std::isfinite(x_lo)) x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;
  if (x_hi == x_lo) x_hi = x_lo + 1;
  if (y_hi == y_lo) y_lo -= 0.5, y_hi += 0.5;
  const double y_pad = 0.05 * (y_hi - y_lo);
  y_lo -= y_pad;
  y_hi += y_pad;

  cv::Mat canvas(params.height, params.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 80, right = 20, top = params.title.empty() ? 20 : 40, bottom = 50;
  const int plot_w = params.width - left - right, plot_h = params.height - top - bottom;
  const auto px = [&](double x) { return left + static_cast<int>(std::lround((x - x_lo) / (x_hi - x_lo) * plot_w)); };
  const auto py = [&](double y) { return top + plot_h - static_cast<int>(std::lround((y - y_lo) / (y_hi - y_lo) * plot_h)); };
  const cv::Scalar grid(225, 225, 225), axis(60, 60, 60);
  const int font = cv::FONT_HERSHEY_SIMPLEX;

  const double xs = tick_step(x_hi - x_lo, 8);
  for (double x = std::ceil(x_lo / xs) * xs; x <= x_hi + 1e-9 * xs; x += xs) {
    cv::line(canvas, {px(x), top}, {px(x), top + plot_h}, grid, 1);
    cv::putText(canvas, tick_text(x), {px(x) - 15, top + plot_h + 18}, font, 0.4, axis, 1, cv::LINE_AA);
  }
  const double ys = tick_step(y_hi - y_lo, 6);
  for (double y = std::ceil(y_lo / ys) * ys; y <= y_hi + 1e-9 * ys; y += ys) {
    cv::line(canvas, {left, py(y)}, {left + plot_w, py(y)}, grid, 1);
    cv::putText(canvas, tick_text(params.log_y ? std::pow(10.0, y) : y), {5, py(y) + 4}, font, 0.4, axis, 1, cv::LINE_AA);
  }
  cv::rectangle(canvas, {left, top}, {left + plot_w, top + plot_h}, axis, 1);
  cv::putText(canvas, params.x_label, {left + plot_w / 2 - 20, params.height - 12}, font, 0.5, axis, 1, cv::LINE_AA);
  if (!params.title.empty()) cv::putText(canvas, params.title, {left, 26}, font, 0.6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);

  for (std::size_t k = 0; k < series.size(); ++k) {
    const auto& c = kPalette[k % kPalette.size()];
    const cv::Scalar colour(c[0], c[1], c[2]);
    std::vector<cv::Point> run;  // consecutive finite samples; a non-finite one breaks the line
    const auto flush = [&] {
      if (run.size() == 1) cv::circle(canvas, run.front(), 2, colour, cv::FILLED, cv::LINE_AA);
      if (run.size() > 1) cv::polylines(canvas, run, false, colour, 2, cv::LINE_AA);
      run.clear();
    };
    for (std::size_t i = 0; i < series[k].x.size(); ++i) {
      const double y = transform(series[k].y[i]);
      if (!std::isfinite(series[k].x[i]) || !std::isfinite(y)) {
        flush();
        continue;
      }
      run.emplace_back(px(series[k].x[i]), py(y));
    }
    flush();
    const int ly = top + 18 + 18 * static_cast<int>(k);
    cv::line(canvas, {left + plot_w - 170, ly - 4}, {left + plot_w - 145, ly - 4}, colour, 2, cv::LINE_AA);
    cv::putText(canvas, series[k].name, {left + plot_w - 140, ly}, font, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }

  Image image;
  image.width = canvas.cols;
  image.height = canvas.rows;
  image.bgr.assign(canvas.data, canvas.data + canvas.total() * 3);
  return image;
}

}  // namespace psa::viz
