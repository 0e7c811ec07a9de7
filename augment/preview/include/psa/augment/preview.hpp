#pragma once
// psa-augment's pictures of a scene (docs/augment.md): a range image (elevation rows x azimuth columns, straight
// ahead in the middle, colour = range, clusters in a fixed colour per id) and a bird's-eye view with boxes and
// heading ticks, written as PNG files. Its own library (psa_augment_preview) because it needs OpenCV, which the
// trainer, linking psa_augment, must not.
#include <filesystem>

#include "psa/augment/scene.hpp"

namespace psa::augment {

struct PreviewParams {
  int range_rows = 64;           // range image rows over the elevation span below
  int range_columns = 1024;      // range image columns over 360 degrees
  double elevation_up_deg = 12;  // top of the range image, degrees (covers v32's +10.67)
  double elevation_down_deg = -32;  // bottom, degrees (covers v32's -30.67)
  int row_scale = 4;             // each range row drawn this many pixels tall
  double bev_half_extent_m = 40;  // BEV shows [-e, e] in x and y, metres
  double bev_resolution_m = 0.08;  // metres per BEV pixel
  double max_range_m = 80;       // range mapped to the end of the colour scale, metres
};

// Atomic PNG files; psa::Error naming the file when encoding or writing fails.
void write_range_png(const std::filesystem::path& path, const Scene& scene, const PreviewParams& params = {});
void write_bev_png(const std::filesystem::path& path, const Scene& scene, const PreviewParams& params = {});

}  // namespace psa::augment
