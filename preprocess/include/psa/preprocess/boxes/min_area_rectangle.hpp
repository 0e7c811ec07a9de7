#pragma once
// Minimum-area enclosing rectangle of a cluster's xy points: CGAL::min_rectangle_2 (rotating calipers) on
// the points' convex hull. An alternative to the L-shape search ("minarea"): exact rather than on an angle
// grid, but driven by the hull alone, so a few outlying points can turn it.
#include <span>

#include "psa/preprocess/boxes/bev_rectangle.hpp"

namespace psa::preprocess {

// Canonical rectangle (l >= w, yaw in [0, pi)). Collinear or coincident points give the segment itself.
// Throws psa::Error for empty input, mismatched lengths or a non-finite coordinate.
BevRectangle fit_min_area_rectangle(std::span<const float> x, std::span<const float> y);

}  // namespace psa::preprocess
