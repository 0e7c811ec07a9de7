#include "psa/preprocess/boxes/pca_rectangle.hpp"

#include <cmath>

#include "xy_input_checks.hpp"

namespace psa::preprocess {

BevRectangle fit_pca_rectangle(std::span<const float> x, std::span<const float> y) {
  detail::check_xy(x, y, "PCA rectangle");
  const double n = static_cast<double>(x.size());
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < x.size(); ++i) mx += x[i], my += y[i];
  mx /= n;
  my /= n;
  double sxx = 0, syy = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double dx = x[i] - mx, dy = y[i] - my;
    sxx += dx * dx;
    syy += dy * dy;
    sxy += dx * dy;
  }
  // Major axis of the 2x2 covariance in closed form; atan2(0, 0) = 0 for an isotropic set.
  const double angle = 0.5 * std::atan2(2 * sxy, sxx - syy);
  return enclosing_rectangle(x, y, angle);
}

}  // namespace psa::preprocess
