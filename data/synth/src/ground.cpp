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

bool GroundLayout::intersect(const double o[3], const double d[3], double t_max, GroundHit& hit) const {
  const GroundSurface& g = base_;
  // Along the ray the base height is quadratic in t: B(t) = b0 + b1 t + b2 t^2.
  const double b0 = g.height(o[0], o[1]);
  const double b1 = g.slope_x * d[0] + g.slope_y * d[1] + 2 * g.curve_x * o[0] * d[0] + 2 * g.curve_y * o[1] * d[1];
  const double b2 = g.curve_x * d[0] * d[0] + g.curve_y * d[1] * d[1];
  // f(t) = ray z - surface z = (o_z - b0 - offset) + (d_z - b1) t - b2 t^2; the ray is above ground while f > 0.
  auto first_root = [&](double offset, double lo, double hi, double& t) {
    const double c0 = o[2] - b0 - offset, c1 = d[2] - b1, c2 = -b2;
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
  };

  int ix = index_x(o[0]), iy = index_y(o[1]);
  const int step_x = d[0] > 0 ? 1 : -1, step_y = d[1] > 0 ? 1 : -1;
  double t = 0;
  for (int guard = 0; guard < 4096; ++guard) {
    // Distance to the next break in x and y.
    double tx = std::numeric_limits<double>::infinity(), ty = tx;
    if (std::abs(d[0]) > 1e-12) {
      const int bi = step_x > 0 ? ix : ix - 1;
      if (bi >= 0 && bi < static_cast<int>(xs_.size())) tx = (xs_[static_cast<std::size_t>(bi)] - o[0]) / d[0];
    }
    if (std::abs(d[1]) > 1e-12) {
      const int bj = step_y > 0 ? iy : iy - 1;
      if (bj >= 0 && bj < static_cast<int>(ys_.size())) ty = (ys_[static_cast<std::size_t>(bj)] - o[1]) / d[1];
    }
    const double t_next = std::min({tx, ty, t_max});
    const GroundCell& c = cell(ix, iy);
    double t_hit;
    if (first_root(c.offset, t, t_next, t_hit)) {
      if (t_hit <= 0 || t_hit > t_max) return false;
      hit.t = t_hit;
      hit.semantic = c.semantic;
      hit.reflectivity = c.reflectivity;
      const double x = o[0] + t_hit * d[0], y = o[1] + t_hit * d[1];
      if (c.semantic == semantic::road && on_lane_marking(x, y)) {
        hit.semantic = semantic::lane_marking;
        hit.reflectivity = 0.45f;
      }
      // Surface normal (-dB/dx, -dB/dy, 1), normalised.
      const double gx = g.slope_x + 2 * g.curve_x * x, gy = g.slope_y + 2 * g.curve_y * y;
      hit.cos_incidence = std::abs(-gx * d[0] - gy * d[1] + d[2]) / std::sqrt(gx * gx + gy * gy + 1);
      return true;
    }
    if (t_next >= t_max) return false;
    // Cross into the neighbouring cell; if it is higher and the ray is below its top, the ray hits the face.
    const bool cross_x = tx <= ty;
    const int nix = cross_x ? ix + step_x : ix, niy = cross_x ? iy : iy + step_y;
    const GroundCell& n = cell(nix, niy);
    if (n.offset > c.offset) {
      const double x = o[0] + t_next * d[0], y = o[1] + t_next * d[1];
      const double z = o[2] + t_next * d[2];
      const double top = g.height(x, y) + n.offset;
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
