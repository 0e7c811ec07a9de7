#include "psa/common/box3d.hpp"

#include <cmath>
#include <numbers>

namespace psa {

bool Box3D::contains(double px, double py, double pz, double margin) const {
  const double dx = px - cx, dy = py - cy;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double lx = c * dx + s * dy;   // rotate into the box frame
  const double ly = -s * dx + c * dy;
  return std::abs(lx) <= l / 2 + margin && std::abs(ly) <= w / 2 + margin && std::abs(pz - cz) <= h / 2 + margin;
}

std::array<std::array<double, 2>, 4> Box3D::bev_corners() const {
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double hx[4] = {l / 2, -l / 2, -l / 2, l / 2};
  const double hy[4] = {w / 2, w / 2, -w / 2, -w / 2};
  std::array<std::array<double, 2>, 4> out{};
  for (int k = 0; k < 4; ++k) out[k] = {cx + c * hx[k] - s * hy[k], cy + s * hx[k] + c * hy[k]};
  return out;
}

double wrap_angle(double a) {
  constexpr double two_pi = 2 * std::numbers::pi;
  a = std::fmod(a + std::numbers::pi, two_pi);
  if (a < 0) a += two_pi;
  return a - std::numbers::pi;
}

}  // namespace psa
