#pragma once
// An oriented rectangle in the bird's-eye (xy) plane: what every box fitting method produces before the
// z extent is added. Canonical form (what the fitters return): l >= w and yaw in [0, pi), because a
// rectangle looks the same after a half turn and the reference code reports the long edge as the heading.
#include <span>

#include "psa/common/box3d.hpp"

namespace psa::preprocess {

struct BevRectangle {
  double cx = 0, cy = 0;  // centre, m
  double l = 0;           // extent along the heading, m (>= w when canonical)
  double w = 0;           // extent across the heading, m
  double yaw = 0;         // heading about +z from +x, rad ([0, pi) when canonical)
};

// Swaps l and w (turning yaw by 90 degrees) when l < w, then wraps yaw into [0, pi).
BevRectangle canonical_rectangle(BevRectangle r);

// The rectangle with edges along e1 = (cos a, sin a) and e2 = (-sin a, cos a) spanning [min1, max1] x
// [min2, max2] in those coordinates, canonicalised.
BevRectangle rectangle_from_extents(double angle, double min1, double max1, double min2, double max2);

// The tightest rectangle at orientation `angle` around the points (xy), canonicalised. Empty input gives
// an all-zero rectangle.
BevRectangle enclosing_rectangle(std::span<const float> x, std::span<const float> y, double angle);

// The upright box of `r` with the z range [z_min, z_max].
Box3D to_box3d(const BevRectangle& r, double z_min, double z_max);

// The heading wrapped into [0, pi).
double wrap_half_turn(double yaw);

}  // namespace psa::preprocess
