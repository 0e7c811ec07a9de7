#include "psa/viz/seg/seg_plots.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "psa/common/error.hpp"

namespace psa::viz::seg {

namespace {

const cv::Scalar kText(230, 230, 230);
const cv::Scalar kBackground(20, 20, 20);

// 24 distinguishable BGR colours (car blue, road magenta-ish as in the SemanticKITTI pictures, then the rest).
constexpr std::array<std::array<std::uint8_t, 3>, 24> kPalette{{
    {245, 150, 100}, {245, 230, 100}, {150, 60, 30},  {180, 30, 80},  {255, 0, 0},    {30, 30, 255},
    {200, 40, 255},  {90, 30, 150},   {255, 0, 255},  {255, 150, 255}, {75, 0, 75},    {75, 0, 175},
    {0, 200, 255},   {50, 120, 255},  {0, 175, 0},    {0, 60, 135},   {80, 240, 150}, {150, 240, 255},
    {0, 0, 255},     {255, 255, 50},  {100, 255, 255}, {128, 128, 255}, {255, 128, 0},  {0, 128, 128},
}};

Image to_image(const cv::Mat& mat) {
  Image out;
  out.width = mat.cols;
  out.height = mat.rows;
  out.bgr.assign(mat.data, mat.data + static_cast<std::size_t>(mat.total()) * 3);
  return out;
}

std::string percent(double v) {
  if (std::isnan(v)) return "-";
  char s[32];
  std::snprintf(s, sizeof s, "%.1f", 100.0 * v);
  return s;
}

// Blue (0) -> yellow (1) ramp.
cv::Scalar heat(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return cv::Scalar(160 * (1 - t) + 20 * t, 30 + 200 * t, 40 + 215 * t);
}

}  // namespace

ConfusionData parse_confusion_json(std::string_view json, const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json);
  } catch (const nlohmann::json::exception& e) {
    throw Error("not valid JSON: " + std::string(e.what()), {source, ""});
  }
  ConfusionData d;
  try {
    d.classes = j.at("classes").get<std::vector<std::string>>();
    d.ignore_class = j.value("ignore_class", -1);
    d.matrix = j.at("matrix").get<std::vector<std::vector<std::uint64_t>>>();
    for (const auto& v : j.at("iou")) d.iou.push_back(v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>());
    d.miou = j.at("miou").is_null() ? std::numeric_limits<double>::quiet_NaN() : j.at("miou").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw Error("not a psa-eval metrics file: " + std::string(e.what()), {source, ""});
  }
  const std::size_t n = d.classes.size();
  if (n == 0) throw Error("metrics file lists no classes", {source, ""});
  if (d.matrix.size() != n || d.iou.size() != n)
    throw Error("matrix has " + std::to_string(d.matrix.size()) + " rows and iou " + std::to_string(d.iou.size()) + " entries for " +
                    std::to_string(n) + " classes",
                {source, ""});
  for (std::size_t r = 0; r < n; ++r)
    if (d.matrix[r].size() != n)
      throw Error("matrix row " + std::to_string(r) + " has " + std::to_string(d.matrix[r].size()) + " entries, expected " + std::to_string(n),
                  {source, ""});
  if (d.ignore_class >= static_cast<int>(n)) throw Error("ignore_class " + std::to_string(d.ignore_class) + " is not a class", {source, ""});
  return d;
}

Image render_confusion(const ConfusionData& data, const ConfusionPlotParams& params) {
  if (params.cell_px < 8 || params.cell_px > 200) throw UsageError("cell size must lie in 8..200 pixels, got " + std::to_string(params.cell_px));
  std::vector<int> shown;
  for (int c = 0; c < static_cast<int>(data.classes.size()); ++c)
    if (!(params.skip_ignore && c == data.ignore_class)) shown.push_back(c);
  if (shown.empty()) throw Error("nothing to draw: the only class is the ignore class");
  const int n = static_cast<int>(shown.size()), cell = params.cell_px;
  const int label_w = 150, top = 40 + 150, iou_w = 70;
  cv::Mat img(top + n * cell + 20, label_w + n * cell + iou_w + 10, CV_8UC3, kBackground);
  const double font = std::max(0.3, cell / 70.0);
  const std::string title = params.title.empty() ? "mIoU " + percent(data.miou) + " %" : params.title;
  cv::putText(img, title, {10, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.6, kText, 1, cv::LINE_AA);
  cv::putText(img, "IoU %", {label_w + n * cell + 8, top - 8}, cv::FONT_HERSHEY_SIMPLEX, font, kText, 1, cv::LINE_AA);
  for (int r = 0; r < n; ++r) {
    const auto& row = data.matrix[static_cast<std::size_t>(shown[static_cast<std::size_t>(r)])];
    std::uint64_t row_sum = 0, max_count = 1;
    for (int c : shown) row_sum += row[static_cast<std::size_t>(c)];
    for (const auto& any_row : data.matrix)
      for (std::uint64_t v : any_row) max_count = std::max(max_count, v);
    const int y = top + r * cell;
    cv::putText(img, data.classes[static_cast<std::size_t>(shown[static_cast<std::size_t>(r)])], {6, y + cell * 2 / 3},
                cv::FONT_HERSHEY_SIMPLEX, font, kText, 1, cv::LINE_AA);
    for (int k = 0; k < n; ++k) {
      const std::uint64_t v = row[static_cast<std::size_t>(shown[static_cast<std::size_t>(k)])];
      const double share = row_sum > 0 ? static_cast<double>(v) / static_cast<double>(row_sum) : 0.0;
      const double t = params.normalise_rows ? share : std::log1p(static_cast<double>(v)) / std::log1p(static_cast<double>(max_count));
      const cv::Rect rect(label_w + k * cell, y, cell - 1, cell - 1);
      cv::rectangle(img, rect, row_sum == 0 ? cv::Scalar(45, 45, 45) : heat(t), cv::FILLED);
      if (row_sum > 0 && share >= 0.005 && cell >= 20) {
        char s[8];
        std::snprintf(s, sizeof s, "%d", static_cast<int>(std::lround(100 * share)));
        cv::putText(img, s, {rect.x + 2, rect.y + cell * 2 / 3}, cv::FONT_HERSHEY_PLAIN, font * 1.6,
                    t > 0.6 ? cv::Scalar(0, 0, 0) : kText, 1, cv::LINE_AA);
      }
    }
    cv::putText(img, percent(data.iou[static_cast<std::size_t>(shown[static_cast<std::size_t>(r)])]),
                {label_w + n * cell + 8, y + cell * 2 / 3}, cv::FONT_HERSHEY_SIMPLEX, font, kText, 1, cv::LINE_AA);
  }
  // Column names, written vertically: draw on a rotated strip.
  cv::Mat strip(cell * n, 150, CV_8UC3, kBackground);
  for (int k = 0; k < n; ++k)
    cv::putText(strip, data.classes[static_cast<std::size_t>(shown[static_cast<std::size_t>(k)])], {4, k * cell + cell * 2 / 3},
                cv::FONT_HERSHEY_SIMPLEX, font, kText, 1, cv::LINE_AA);
  cv::Mat rotated;
  cv::rotate(strip, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  rotated.copyTo(img(cv::Rect(label_w, 40, rotated.cols, rotated.rows)));
  return to_image(img);
}

std::array<std::uint8_t, 3> class_colour_bgr(int train_id, int ignore_class) {
  if (train_id == ignore_class || train_id < 0) return {70, 70, 70};
  return kPalette[static_cast<std::size_t>(train_id) % kPalette.size()];
}

Image render_seg_bev(const PointCloud& cloud, std::span<const std::uint16_t> ground_truth, std::span<const std::uint16_t> prediction,
                     const std::vector<std::string>& class_names, int ignore_class, const SegBevParams& params) {
  params.view.validate();
  check_per_point_size(ground_truth.size(), cloud.size(), "ground truth");
  check_per_point_size(prediction.size(), cloud.size(), "prediction");
  if (params.legend_width_px < 0) throw UsageError("legend width must be >= 0, got " + std::to_string(params.legend_width_px));
  const std::size_t classes = class_names.size();
  for (std::size_t i = 0; i < cloud.size(); ++i)
    if (ground_truth[i] >= classes || prediction[i] >= classes)
      throw Error("point " + std::to_string(i) + " has class " + std::to_string(std::max(ground_truth[i], prediction[i])) + ", the map has " +
                  std::to_string(classes) + " classes");
  const int side = params.view.image_size();
  cv::Mat img(side, 3 * side + params.legend_width_px, CV_8UC3, kBackground);
  const double range = params.view.range_m, ppm = params.view.pixels_per_metre;
  const char* titles[] = {"ground truth", "prediction", "errors (green ok, red wrong)"};
  for (int panel = 0; panel < 3; ++panel) {
    cv::Mat view = img(cv::Rect(panel * side, 0, side, side));
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (!cloud.is_finite(i)) continue;
      // +x up, +y left, as psa-view.
      const int px = static_cast<int>(std::floor((range - (cloud.y[i] - params.view.centre_y)) * ppm));
      const int py = static_cast<int>(std::floor((range - (cloud.x[i] - params.view.centre_x)) * ppm));
      if (px < 0 || py < 0 || px >= side || py >= side) continue;
      std::array<std::uint8_t, 3> c;
      if (panel == 0)
        c = class_colour_bgr(ground_truth[i], ignore_class);
      else if (panel == 1)
        c = class_colour_bgr(prediction[i], ignore_class);
      else if (ground_truth[i] == ignore_class)
        c = {60, 60, 60};
      else
        c = ground_truth[i] == prediction[i] ? std::array<std::uint8_t, 3>{60, 200, 60} : std::array<std::uint8_t, 3>{40, 40, 230};
      if (params.view.point_radius_px == 0)
        view.at<cv::Vec3b>(py, px) = cv::Vec3b(c[0], c[1], c[2]);
      else
        cv::circle(view, {px, py}, params.view.point_radius_px, cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
    }
    cv::putText(view, titles[panel], {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1, cv::LINE_AA);
    if (panel == 0 && !params.view.title.empty())
      cv::putText(view, params.view.title, {8, 40}, cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1, cv::LINE_AA);
    cv::line(img, {panel * side + side - 1, 0}, {panel * side + side - 1, side - 1}, cv::Scalar(90, 90, 90));
  }
  if (params.legend_width_px > 0)
    for (std::size_t c = 0; c < classes; ++c) {
      const int y = 14 + static_cast<int>(c) * 16;
      if (y + 4 > side) break;
      const auto col = class_colour_bgr(static_cast<int>(c), ignore_class);
      cv::rectangle(img, cv::Rect(3 * side + 8, y - 9, 10, 10), cv::Scalar(col[0], col[1], col[2]), cv::FILLED);
      cv::putText(img, std::to_string(c) + " " + class_names[c], {3 * side + 24, y}, cv::FONT_HERSHEY_SIMPLEX, 0.4, kText, 1, cv::LINE_AA);
    }
  return to_image(img);
}

}  // namespace psa::viz::seg
