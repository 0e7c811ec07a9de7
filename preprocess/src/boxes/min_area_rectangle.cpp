#include "psa/preprocess/boxes/min_area_rectangle.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/convex_hull_2.h>
#include <CGAL/min_quadrilateral_2.h>

#include <cmath>
#include <iterator>
#include <vector>

#include "xy_input_checks.hpp"

namespace psa::preprocess {
namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point2 = Kernel::Point_2;
}  // namespace

BevRectangle fit_min_area_rectangle(std::span<const float> x, std::span<const float> y) {
  detail::check_xy(x, y, "min-area rectangle");
  // Relative coordinates keep the constructed rectangle corners accurate far from the sensor.
  const double ox = x[0], oy = y[0];
  std::vector<Point2> points;
  points.reserve(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) points.emplace_back(x[i] - ox, y[i] - oy);
  std::vector<Point2> hull;
  CGAL::convex_hull_2(points.begin(), points.end(), std::back_inserter(hull));
  if (hull.size() <= 2) {
    const double angle = hull.size() == 2 ? std::atan2(hull[1].y() - hull[0].y(), hull[1].x() - hull[0].x()) : 0.0;
    return enclosing_rectangle(x, y, angle);
  }
  std::vector<Point2> corners;
  CGAL::min_rectangle_2(hull.begin(), hull.end(), std::back_inserter(corners));
  // The orientation is all we take from CGAL; the extents come from the points themselves, so the
  // rectangle encloses every point whatever the rounding of the constructed corners.
  double angle = 0;
  if (corners.size() == 4) {
    // The longer of the first two edges, so a near-square's heading does not depend on which corner CGAL
    // reports first.
    const double ax = corners[1].x() - corners[0].x(), ay = corners[1].y() - corners[0].y();
    const double bx = corners[2].x() - corners[1].x(), by = corners[2].y() - corners[1].y();
    angle = ax * ax + ay * ay >= bx * bx + by * by ? std::atan2(ay, ax) : std::atan2(by, bx);
  }
  return enclosing_rectangle(x, y, angle);
}

}  // namespace psa::preprocess
