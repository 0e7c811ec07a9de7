#pragma once
// The ground of a synthetic street: a smooth base surface (slope and gentle curvature) plus raised or lowered
// cells on a grid of world-axis-aligned strips (road, parking, curbs and raised sidewalks, terrain, other
// ground). The vertical faces where neighbouring cells differ in height are the curbs. Rays are intersected
// analytically cell by cell, so the test is exact and costs one quadratic per cell crossed.
#include <cstdint>
#include <vector>

namespace psa::synth {

// z = z0 + slope_x x + slope_y y + curve_x x^2 + curve_y y^2, world frame, metres.
struct GroundSurface {
  double z0 = 0;       // height at the world origin
  double slope_x = 0;  // dz/dx at the origin (along the road)
  double slope_y = 0;  // dz/dy at the origin (across the road)
  double curve_x = 0;  // curvature along the road (1/m); > 0 is a valley
  double curve_y = 0;  // curvature across the road; < 0 is a crowned road
  double height(double x, double y) const { return z0 + slope_x * x + slope_y * y + curve_x * x * x + curve_y * y * y; }
};

struct GroundCell {
  double offset = 0;               // height above the base surface, metres (sidewalks +0.12 ...)
  std::uint16_t semantic = 40;     // raw SemanticKITTI ground class
  float reflectivity = 0.2f;       // diffuse reflectivity 0-1
};

// Painted lines on road cells: points within half_width of y get the lane-marking class.
struct LaneLine {
  double y = 0;            // world y of the line centre, metres
  double half_width = 0.075;  // metres
  double dash = 3.0;       // painted length, metres (0 = solid)
  double gap = 6.0;        // unpainted length between dashes, metres
};

struct GroundHit {
  double t = 0;               // distance along the ray, metres
  double cos_incidence = 1;   // |cos| between ray and surface normal
  std::uint16_t semantic = 0;
  float reflectivity = 0.2f;
};

class GroundLayout {
 public:
  GroundLayout() = default;
  // x_breaks and y_breaks must be strictly increasing; cells has (x_breaks.size()+1)*(y_breaks.size()+1)
  // entries, index = ix * (y_breaks.size()+1) + iy, and the outer cells extend to infinity.
  GroundLayout(GroundSurface base, std::vector<double> x_breaks, std::vector<double> y_breaks,
               std::vector<GroundCell> cells, std::vector<LaneLine> lanes = {});

  // Ground height (surface of the cell) at a world position.
  double height_at(double x, double y) const;
  const GroundCell& cell_at(double x, double y) const;
  // Class at a world position, lane markings included.
  std::uint16_t semantic_at(double x, double y) const;
  // First intersection of the ray o + t d (d unit) with t in (0, t_max]; false if none.
  bool intersect(const double o[3], const double d[3], double t_max, GroundHit& hit) const;

  const GroundSurface& base() const { return base_; }
  const std::vector<double>& x_breaks() const { return xs_; }
  const std::vector<double>& y_breaks() const { return ys_; }
  // The largest height difference between neighbouring cells (the tallest curb), metres.
  double max_step() const;

 private:
  int index_x(double x) const;
  int index_y(double y) const;
  const GroundCell& cell(int ix, int iy) const {
    return cells_[static_cast<std::size_t>(ix) * (ys_.size() + 1) + static_cast<std::size_t>(iy)];
  }
  bool on_lane_marking(double x, double y) const;

  GroundSurface base_;
  std::vector<double> xs_, ys_;
  std::vector<GroundCell> cells_{GroundCell{}};
  std::vector<LaneLine> lanes_;
};

}  // namespace psa::synth
