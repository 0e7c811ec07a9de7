#pragma once
// Bird's-eye views of a frame for people tuning the clustering by eye: points coloured by cluster (ground
// grey, noise dark grey), fitted boxes drawn with a heading tick, rejected clusters' boxes in red with
// their rejection tag, and optional ground-truth boxes. +x (forward) points up, +y (left) points left.
#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/data/boxes_json.hpp"

namespace psa::viz {

struct BevViewParams {
  double range_m = 40;             // half-width of the square view, m (the image spans 2 range_m)
  double pixels_per_metre = 10;    // resolution
  double centre_x = 0;             // view centre in the sensor frame, m
  double centre_y = 0;             // view centre in the sensor frame, m
  int point_radius_px = 1;         // drawn point radius; 0 = single pixels
  bool draw_rejected = true;       // draw the boxes of rejected clusters (red, with their tag)
  bool draw_tags = true;           // write rejection tags next to rejected boxes
  std::string title;               // text in the top-left corner (e.g. the frame id); empty = none

  void validate() const;  // psa::UsageError naming the offending value
  // Image side in pixels: round(2 range_m pixels_per_metre).
  int image_size() const;
};

// 8-bit BGR pixels, row-major, rows of width * 3 bytes.
struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> bgr;
};

// Renders one frame. `labels` (per point; -2 ground, -1 noise, >= 0 cluster) may be empty (all points
// drawn as noise); otherwise it must match the cloud (psa::Error with both numbers). `boxes` and `gt` may
// be empty. Non-finite points are skipped.
Image render_bev(const PointCloud& cloud, std::span<const std::int32_t> labels,
                 std::span<const cache::BoxRecord> boxes, std::span<const data::GtBox> gt,
                 const BevViewParams& params);

// The distinct colour cluster `id` is drawn in (stable across frames and runs).
std::array<std::uint8_t, 3> cluster_colour_bgr(std::int32_t id);

// PNG bytes of `image`; writes it atomically to `path` (psa::Error naming the file on failure).
std::string encode_png(const Image& image);
void write_png(const std::filesystem::path& path, const Image& image);

}  // namespace psa::viz
