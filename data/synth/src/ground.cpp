#include "psa/synth/ground.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "psa/common/error.hpp"
#include "psa/synth/semantic_ids.hpp"

namespace psa::synth {

GroundLayout::GroundLayout(GroundSurface base, std::vector<double> x_breaks, std::vector<double> y_breaks,
                           std::vector<GroundCell> cells, std::vector<LaneLine> lanes)
    : base_(base), xs_(std::move(x_breaks)), ys_(std::move(y_breaks)), cells_(std::move(cells)), lanes_(std::move(lanes)) {
  const std::size_t expected = (xs_.size() + 1) * (ys_.size() + 1);
  if (cells_.size() != expected)
    throw Error("ground layout has " + std::to_string(cells_.size()) + " cells, the " + std::to_string(xs_.size()) +
                " x and " + std::to_string(ys_.size()) + " y breaks need " + std::to_string(expected));
  for (const auto* v : {&xs_, &ys_})
    for (std::size_t i = 1; i < v->size(); ++i)
      if (!((*v)[i] > (*v)[i - 1])) throw Error("ground layout breaks must increase strictly");
}

int GroundLayout::index_x(double x) const {
  return static_cast<int>(std::upper_bound(xs_.begin(), xs_.end(), x) - xs_.begin());
}
int GroundLayout::index_y(double y) const {
  return static_cast<int>(std::upper_bound(ys_.begin(), ys_.end(), y) - ys_.begin());
}

const GroundCell& GroundLayout::cell_at(double x, double y) const { return cell(index_x(x), index_y(y)); }

double GroundLayout::height_at(double x, double y) const { return base_.height(x, y) + cell_at(x, y).offset; }

bool GroundLayout::on_lane_marking(double x, double y) const {
  for (const auto& l : lanes_) {
    if (std::abs(y - l.y) > l.half_width) continue;
    if (l.dash <= 0) return true;
    const double period = l.dash + l.gap;
    double phase = std::fmod(x, period);
    if (phase < 0) phase += period;
    if (phase < l.dash) return true;
  }
  return false;
}

std::uint16_t GroundLayout::semantic_at(double x, double y) const {
  const GroundCell& c = cell_at(x, y);
  if (c.semantic == semantic::road && on_lane_marking(x, y)) return semantic::lane_marking;
  return c.semantic;
}

double GroundLayout::max_step() const {
  double m = 0;
  const int nx = static_cast<int>(xs_.size()) + 1, ny = static_cast<int>(ys_.size()) + 1;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      if (i + 1 < nx) m = std::max(m, std::abs(cell(i, j).offset - cell(i + 1, j).offset));
      if (j + 1 < ny) m = std::max(m, std::abs(cell(i, j).offset - cell(i, j + 1).offset));
    }
  return m;
}

namespace {

// Along a ray o + t d the base height is quadratic in t, B(t) = b0 + b1 t + b2 t^2, so the ray's height above a
// cell raised by h is f(t) = (o_z - b0 - h) + (d_z - b1) t - b2 t^2: the ray is above the ground while f > 0.
struct RayAboveBase {
  double z0 = 0;     // o_z - b0, metres
  double slope = 0;  // d_z - b1
  double curve = 0;  // -b2, 1/m
};

RayAboveBase ray_above_base(const GroundSurface& g, const double o[3], const double d[3]) {
  const double b0 = g.height(o[0], o[1]);
  const double b1 = g.slope_x * d[0] + g.slope_y * d[1] + 2 * g.curve_x * o[0] * d[0] + 2 * g.curve_y * o[1] * d[1];
  const double b2 = g.curve_x * d[0] * d[0] + g.curve_y * d[1] * d[1];
  return {o[2] - b0, d[2] - b1, -b2};
}

// The first t in [lo, hi] where the ray meets a cell raised by `offset`.
bool first_root(const RayAboveBase& ray, double offset, double lo, double hi, double& t) {
  const double c0 = ray.z0 - offset, c1 = ray.slope, c2 = ray.curve;
  const double f_lo = c0 + c1 * lo + c2 * lo * lo;
  if (f_lo <= 0) {  // already at or below the surface where the cell starts (only at a rising face)
    t = lo;
    return true;
  }
  if (std::abs(c2) < 1e-15) {
    if (c1 >= 0) return false;
    t = -c0 / c1;
    return t >= lo && t <= hi;
  }
  const double disc = c1 * c1 - 4 * c2 * c0;
  if (disc < 0) return false;
  const double s = std::sqrt(disc);
  // Numerically stable pair of roots.
  const double q = -0.5 * (c1 + (c1 >= 0 ? s : -s));
  double r1 = q / c2, r2 = q != 0 ? c0 / q : r1;
  if (r1 > r2) std::swap(r1, r2);
  for (double r : {r1, r2})
    if (r >= lo && r <= hi) {
      t = r;
      return true;
    }
  return false;
}

// Ray distance from the origin coordinate `o` (direction `d`) to the next break after cell `index`; inf when the
// ray runs parallel to the breaks or the cell is the outermost one.
double distance_to_break(const std::vector<double>& breaks, int index, double o, double d) {
  if (std::abs(d) <= 1e-12) return std::numeric_limits<double>::infinity();
  const int next = d > 0 ? index : index - 1;
  if (next < 0 || next >= static_cast<int>(breaks.size())) return std::numeric_limits<double>::infinity();
  return (breaks[static_cast<std::size_t>(next)] - o) / d;
}

// Fills `hit` for a ray with direction d meeting cell c's top surface at distance t, above (x, y).
void surface_hit(const GroundSurface& g, const GroundCell& c, bool lane_marking, double x, double y, const double d[3],
                 double t, GroundHit& hit) {
  hit.t = t;
  hit.semantic = lane_marking ? semantic::lane_marking : c.semantic;
  hit.reflectivity = lane_marking ? 0.45f : c.reflectivity;
  // Surface normal (-dB/dx, -dB/dy, 1), normalised.
  const double gx = g.slope_x + 2 * g.curve_x * x, gy = g.slope_y + 2 * g.curve_y * y;
  hit.cos_incidence = std::abs(-gx * d[0] - gy * d[1] + d[2]) / std::sqrt(gx * gx + gy * gy + 1);
}

}  // namespace

bool GroundLayout::intersect(const double o[3], const double d[3], double t_max, GroundHit& hit) const {
  const RayAboveBase ray = ray_above_base(base_, o, d);
  int ix = index_x(o[0]), iy = index_y(o[1]);
  double t = 0;
  // Walk the cells the ray crosses in its bird's-eye projection, nearest first.
  for (int guard = 0; guard < 4096; ++guard) {
    const double tx = distance_to_break(xs_, ix, o[0], d[0]), ty = distance_to_break(ys_, iy, o[1], d[1]);
    const double t_next = std::min({tx, ty, t_max});
    const GroundCell& c = cell(ix, iy);
    double t_hit;
    if (first_root(ray, c.offset, t, t_next, t_hit)) {
      if (t_hit <= 0 || t_hit > t_max) return false;
      const double x = o[0] + t_hit * d[0], y = o[1] + t_hit * d[1];
      surface_hit(base_, c, c.semantic == semantic::road && on_lane_marking(x, y), x, y, d, t_hit, hit);
      return true;
    }
    if (t_next >= t_max) return false;
    // Cross into the neighbouring cell; if it is higher and the ray is below its top, the ray hits the face.
    const bool cross_x = tx <= ty;
    const int nix = cross_x ? ix + (d[0] > 0 ? 1 : -1) : ix, niy = cross_x ? iy : iy + (d[1] > 0 ? 1 : -1);
    const GroundCell& n = cell(nix, niy);
    if (n.offset > c.offset) {
      const double x = o[0] + t_next * d[0], y = o[1] + t_next * d[1];
      const double z = o[2] + t_next * d[2];
      const double top = base_.height(x, y) + n.offset;
      if (z <= top && t_next > 0) {
        hit.t = t_next;
        // A curb face belongs to the raised cell (SemanticKITTI labels curbs as sidewalk).
        hit.semantic = n.semantic == semantic::road ? c.semantic : n.semantic;
        hit.reflectivity = n.reflectivity;
        hit.cos_incidence = std::abs(cross_x ? d[0] : d[1]);
        return true;
      }
    }
    ix = nix;
    iy = niy;
    t = t_next;
  }
  return false;
}

}  // namespace psa::synth
