#include "psa/common/cache/cluster_cache.hpp"
#include "psa/viz/bev_view.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"

namespace psa::viz {
namespace {

const cv::Scalar kGround(110, 110, 110);
const cv::Scalar kNoise(60, 60, 60);
const cv::Scalar kRejected(40, 40, 230);
const cv::Scalar kGroundTruth(255, 255, 255);
const cv::Scalar kText(230, 230, 230);

// Sensor-frame metres to pixel coordinates: +x up, +y left.
struct Projection {
  double cx, cy, range, ppm;
  cv::Point2d operator()(double x, double y) const { return {(range - (y - cy)) * ppm, (range - (x - cx)) * ppm}; }
};

cv::Point to_pixel(const cv::Point2d& p) {
  return {static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))};
}

// Footprint outline and a heading tick from the centre to the front edge.
void draw_box(cv::Mat& img, const Projection& proj, const Box3D& b, const cv::Scalar& colour, int thickness) {
  std::vector<cv::Point> poly;
  for (const auto& c : b.bev_corners()) poly.push_back(to_pixel(proj(c[0], c[1])));
  cv::polylines(img, poly, true, colour, thickness, cv::LINE_AA);
  const double fx = b.cx + 0.5 * b.l * std::cos(b.yaw), fy = b.cy + 0.5 * b.l * std::sin(b.yaw);
  cv::line(img, to_pixel(proj(b.cx, b.cy)), to_pixel(proj(fx, fy)), colour, thickness, cv::LINE_AA);
}

}  // namespace

void BevViewParams::validate() const {
  if (!(range_m > 0) || !std::isfinite(range_m)) throw UsageError("view range " + std::to_string(range_m) + " m must be > 0");
  if (!(pixels_per_metre > 0) || !std::isfinite(pixels_per_metre))
    throw UsageError("view resolution " + std::to_string(pixels_per_metre) + " px/m must be > 0");
  if (!std::isfinite(centre_x) || !std::isfinite(centre_y)) throw UsageError("view centre must be finite");
  if (point_radius_px < 0 || point_radius_px > 20)
    throw UsageError("point radius " + std::to_string(point_radius_px) + " px must be in [0, 20]");
  const double side = 2 * range_m * pixels_per_metre;
  if (side < 16 || side > 16384)
    throw UsageError("view of " + std::to_string(std::lround(side)) +
                     " px per side (2 x range x resolution) must be in [16, 16384]");
}

int BevViewParams::image_size() const { return static_cast<int>(std::lround(2 * range_m * pixels_per_metre)); }

std::array<std::uint8_t, 3> cluster_colour_bgr(std::int32_t id) {
  // Hue from a hash of the id, so neighbouring ids (often neighbouring objects) differ; full saturation
  // and a bright value stand out from the grey ground.
  const std::uint64_t h = hash64(&id, sizeof id, 0x5eed);
  const double hue = static_cast<double>(h % 360);
  const double value = 0.75 + 0.25 * static_cast<double>((h >> 16) % 2);
  const double c = value, hp = hue / 60.0, x = c * (1 - std::abs(std::fmod(hp, 2.0) - 1));
  double r = 0, g = 0, b = 0;
  if (hp < 1) r = c, g = x;
  else if (hp < 2) r = x, g = c;
  else if (hp < 3) g = c, b = x;
  else if (hp < 4) g = x, b = c;
  else if (hp < 5) r = x, b = c;
  else r = c, b = x;
  auto byte = [](double v) { return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255)); };
  return {byte(b), byte(g), byte(r)};
}

Image render_bev(const PointCloud& cloud, std::span<const std::int32_t> labels,
                 std::span<const cache::BoxRecord> boxes, std::span<const data::GtBox> gt,
                 const BevViewParams& params) {
  params.validate();
  if (!labels.empty()) check_per_point_size(labels.size(), cloud.size(), "labels");
  const int side = params.image_size();
  cv::Mat img(side, side, CV_8UC3, cv::Scalar(0, 0, 0));
  const Projection proj{params.centre_x, params.centre_y, params.range_m, params.pixels_per_metre};

  // Ground first, then noise, then clusters, so objects are never hidden under the road.
  for (int pass = 0; pass < 3; ++pass) {
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const std::int32_t label = labels.empty() ? cache::kNoiseLabel : labels[i];
      const int layer = label == cache::kGroundLabel ? 0 : (label == cache::kNoiseLabel ? 1 : 2);
      if (layer != pass || !std::isfinite(cloud.x[i]) || !std::isfinite(cloud.y[i])) continue;
      const cv::Point p = to_pixel(proj(cloud.x[i], cloud.y[i]));
      if (p.x < 0 || p.y < 0 || p.x >= side || p.y >= side) continue;
      cv::Scalar colour = layer == 0 ? kGround : kNoise;
      if (layer == 2) {
        const auto c = cluster_colour_bgr(label);
        colour = cv::Scalar(c[0], c[1], c[2]);
      }
      if (params.point_radius_px == 0) {
        img.at<cv::Vec3b>(p.y, p.x) = cv::Vec3b(static_cast<std::uint8_t>(colour[0]),
                                                static_cast<std::uint8_t>(colour[1]),
                                                static_cast<std::uint8_t>(colour[2]));
      } else {
        cv::circle(img, p, params.point_radius_px, colour, cv::FILLED);
      }
    }
  }

  for (const auto& g : gt) draw_box(img, proj, g.box, kGroundTruth, 1);
  for (const auto& rec : boxes) {
    if (rec.accepted()) {
      const auto c = cluster_colour_bgr(rec.cluster);
      draw_box(img, proj, rec.box, cv::Scalar(c[0], c[1], c[2]), 2);
    } else if (params.draw_rejected) {
      draw_box(img, proj, rec.box, kRejected, 1);
      if (params.draw_tags) {
        const cv::Point at = to_pixel(proj(rec.box.cx, rec.box.cy)) + cv::Point(4, -4);
        cv::putText(img, rec.tag, at, cv::FONT_HERSHEY_PLAIN, 0.8, kRejected, 1, cv::LINE_AA);
      }
    }
  }
  // The sensor: a small cross at the origin.
  const cv::Point o = to_pixel(proj(0, 0));
  cv::line(img, o - cv::Point(5, 0), o + cv::Point(5, 0), kText, 1);
  cv::line(img, o - cv::Point(0, 5), o + cv::Point(0, 5), kText, 1);

  std::size_t accepted = 0;
  for (const auto& rec : boxes) accepted += rec.accepted() ? 1 : 0;
  char legend[160];
  std::snprintf(legend, sizeof legend, "%zu boxes, %zu accepted, %zu rejected (red)%s; %.0f m x %.0f m",
                boxes.size(), accepted, boxes.size() - accepted, gt.empty() ? "" : ", GT white",
                2 * params.range_m, 2 * params.range_m);
  int y = 16;
  if (!params.title.empty()) {
    cv::putText(img, params.title, {6, y}, cv::FONT_HERSHEY_PLAIN, 1.1, kText, 1, cv::LINE_AA);
    y += 16;
  }
  cv::putText(img, legend, {6, y}, cv::FONT_HERSHEY_PLAIN, 0.9, kText, 1, cv::LINE_AA);

  Image out;
  out.width = side;
  out.height = side;
  out.bgr.assign(img.data, img.data + img.total() * img.elemSize());
  return out;
}

std::string encode_png(const Image& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.bgr.size() != static_cast<std::size_t>(image.width) * image.height * 3)
    throw Error("cannot encode a " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                " image with " + std::to_string(image.bgr.size()) + " bytes of pixels");
  const cv::Mat mat(image.height, image.width, CV_8UC3, const_cast<std::uint8_t*>(image.bgr.data()));
  std::vector<std::uint8_t> buf;
  if (!cv::imencode(".png", mat, buf)) throw Error("PNG encoding failed");
  return std::string(buf.begin(), buf.end());
}

void write_png(const std::filesystem::path& path, const Image& image) {
  const std::string bytes = encode_png(image);
  write_file_atomic(path, bytes);
}

}  // namespace psa::viz
