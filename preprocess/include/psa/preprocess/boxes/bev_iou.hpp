#pragma once
// Bird's-eye-view overlap of two upright boxes: their rotated footprints intersected exactly (convex
// polygon clipping), divided by the union.
#include "psa/common/box3d.hpp"

namespace psa::preprocess {

// Area of the intersection of the two footprints, m^2.
double bev_intersection_area(const Box3D& a, const Box3D& b);
// Intersection over union of the footprints in [0, 1]; 0 when both footprints have zero area.
double bev_iou(const Box3D& a, const Box3D& b);

}  // namespace psa::preprocess
