#include "psa/augment/preview.hpp"

#include <cmath>
#include <numbers>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::augment {

namespace fs = std::filesystem;

namespace {


cv::Scalar cluster_colour(std::int32_t id) {
  // A fixed hash to a bright hue, so one cluster keeps its colour across the three views.
  const std::uint32_t h = static_cast<std::uint32_t>(id) * 2654435761u;
  return {static_cast<double>(64 + (h & 0xbf)), static_cast<double>(64 + ((h >> 8) & 0xbf)),
          static_cast<double>(64 + ((h >> 16) & 0xbf))};
}

void write_png(const fs::path& path, const cv::Mat& image) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", image, bytes)) throw Error("PNG encoding failed", {path.string(), ""});
  write_file_atomic(path, bytes.data(), bytes.size());
}

cv::Mat range_image(const Scene& s, const PreviewParams& p) {
  cv::Mat ranges(p.range_rows, p.range_columns, CV_32F, cv::Scalar(0));
  cv::Mat ids(p.range_rows, p.range_columns, CV_32S, cv::Scalar(kNoCluster));
  const double span = p.elevation_up_deg - p.elevation_down_deg;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double x = s.cloud.x[i], y = s.cloud.y[i], z = s.cloud.z[i];
    const double d = std::sqrt(x * x + y * y + z * z);
    if (d <= 0) continue;
    const double el = std::asin(z / d) * 180 / std::numbers::pi;
    const int row = static_cast<int>(std::floor((p.elevation_up_deg - el) / span * p.range_rows));
    // Straight ahead in the middle, as the range images of the paper's figures.
    const double az = std::atan2(y, x);
    const int col = static_cast<int>(std::floor((0.5 - az / (2 * std::numbers::pi)) * p.range_columns)) % p.range_columns;
    if (row < 0 || row >= p.range_rows || col < 0) continue;
    float& cell = ranges.at<float>(row, col);
    if (cell == 0 || d < cell) {
      cell = static_cast<float>(d);
      ids.at<std::int32_t>(row, col) = s.cluster[i];
    }
  }
  cv::Mat grey(p.range_rows, p.range_columns, CV_8U, cv::Scalar(0));
  for (int r = 0; r < p.range_rows; ++r)
    for (int c = 0; c < p.range_columns; ++c) {
      const float d = ranges.at<float>(r, c);
      if (d > 0) grey.at<unsigned char>(r, c) = static_cast<unsigned char>(255 - std::min(d / p.max_range_m, 1.0) * 205);
    }
  cv::Mat colour;
  cv::applyColorMap(grey, colour, cv::COLORMAP_VIRIDIS);
  for (int r = 0; r < p.range_rows; ++r)
    for (int c = 0; c < p.range_columns; ++c) {
      if (ranges.at<float>(r, c) == 0) colour.at<cv::Vec3b>(r, c) = {0, 0, 0};
      const auto id = ids.at<std::int32_t>(r, c);
      if (id >= 0) {
        const auto k = cluster_colour(id);
        colour.at<cv::Vec3b>(r, c) = {static_cast<unsigned char>(k[0]), static_cast<unsigned char>(k[1]),
                                      static_cast<unsigned char>(k[2])};
      }
    }
  cv::Mat tall;
  cv::resize(colour, tall, cv::Size(p.range_columns, p.range_rows * p.row_scale), 0, 0, cv::INTER_NEAREST);
  return tall;
}

cv::Mat bev_image(const Scene& s, const PreviewParams& p) {
  const int size = static_cast<int>(2 * p.bev_half_extent_m / p.bev_resolution_m);
  cv::Mat img(size, size, CV_8UC3, cv::Scalar(20, 20, 20));
  // +x up, +y left: the usual vehicle-frame view.
  const auto to_pixel = [&](double x, double y) {
    return cv::Point(static_cast<int>((p.bev_half_extent_m - y) / p.bev_resolution_m),
                     static_cast<int>((p.bev_half_extent_m - x) / p.bev_resolution_m));
  };
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto px = to_pixel(s.cloud.x[i], s.cloud.y[i]);
    if (px.x < 0 || px.y < 0 || px.x >= size || px.y >= size) continue;
    const auto id = s.cluster[i];
    const cv::Scalar k = id >= 0 ? cluster_colour(id) : cv::Scalar(150, 150, 150);
    img.at<cv::Vec3b>(px) = {static_cast<unsigned char>(k[0]), static_cast<unsigned char>(k[1]),
                             static_cast<unsigned char>(k[2])};
  }
  for (const auto& b : s.boxes) {
    const auto corners = b.box.bev_corners();
    std::vector<cv::Point> poly;
    for (const auto& c : corners) poly.push_back(to_pixel(c[0], c[1]));
    cv::polylines(img, poly, true, cluster_colour(b.cluster), 1, cv::LINE_AA);
    // Heading tick from the centre to the front edge.
    const auto centre = to_pixel(b.box.cx, b.box.cy);
    const auto front = to_pixel(b.box.cx + std::cos(b.box.yaw) * b.box.l / 2, b.box.cy + std::sin(b.box.yaw) * b.box.l / 2);
    cv::line(img, centre, front, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  cv::circle(img, to_pixel(0, 0), 3, cv::Scalar(0, 0, 255), cv::FILLED);
  return img;
}

}  // namespace

void write_range_png(const fs::path& path, const Scene& scene, const PreviewParams& params) { write_png(path, range_image(scene, params)); }
void write_bev_png(const fs::path& path, const Scene& scene, const PreviewParams& params) { write_png(path, bev_image(scene, params)); }

}  // namespace psa::augment
