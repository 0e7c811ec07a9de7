#include "psa/preprocess/boxes/bev_rectangle.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

namespace psa::preprocess {

double wrap_half_turn(double yaw) {
  constexpr double pi = std::numbers::pi;
  double a = std::fmod(yaw, pi);
  if (a < 0) a += pi;
  // fmod of a value just below a multiple of pi can round up to pi itself.
  if (a >= pi) a -= pi;
  return a;
}

BevRectangle canonical_rectangle(BevRectangle r) {
  if (r.l < r.w) {
    std::swap(r.l, r.w);
    r.yaw += std::numbers::pi / 2;
  }
  r.yaw = wrap_half_turn(r.yaw);
  return r;
}

BevRectangle rectangle_from_extents(double angle, double min1, double max1, double min2, double max2) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double m1 = 0.5 * (min1 + max1), m2 = 0.5 * (min2 + max2);
  BevRectangle r;
  r.cx = c * m1 - s * m2;
  r.cy = s * m1 + c * m2;
  r.l = max1 - min1;
  r.w = max2 - min2;
  r.yaw = angle;
  return canonical_rectangle(r);
}

BevRectangle enclosing_rectangle(std::span<const float> x, std::span<const float> y, double angle) {
  if (x.empty()) return {};
  const double c = std::cos(angle), s = std::sin(angle);
  double min1 = std::numeric_limits<double>::infinity(), max1 = -min1, min2 = min1, max2 = -min1;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double p = c * x[i] + s * y[i], q = -s * x[i] + c * y[i];
    min1 = std::min(min1, p);
    max1 = std::max(max1, p);
    min2 = std::min(min2, q);
    max2 = std::max(max2, q);
  }
  return rectangle_from_extents(angle, min1, max1, min2, max2);
}

Box3D to_box3d(const BevRectangle& r, double z_min, double z_max) {
  Box3D b;
  b.cx = r.cx;
  b.cy = r.cy;
  b.cz = 0.5 * (z_min + z_max);
  b.l = r.l;
  b.w = r.w;
  b.h = z_max - z_min;
  b.yaw = r.yaw;
  return b;
}

}  // namespace psa::preprocess
