#pragma once
// Overlap of upright boxes: the bird's-eye-view footprints intersected exactly (convex polygon clipping) and the
// 3-D IoU (footprint intersection times the shared height). One implementation for box evaluation, NMS and the
// KITTI detection metrics.
#include "psa/common/box3d.hpp"

namespace psa {

// Area of the intersection of the two footprints, m^2.
double bev_intersection_area(const Box3D& a, const Box3D& b);
// Intersection over union of the footprints in [0, 1]; 0 when both footprints have zero area.
double bev_iou(const Box3D& a, const Box3D& b);
// Length of the z interval the two boxes share, m (0 when they are apart or touch).
double vertical_overlap(const Box3D& a, const Box3D& b);
// Intersection over union of the volumes in [0, 1]; 0 when both boxes have zero volume.
double box_iou_3d(const Box3D& a, const Box3D& b);

}  // namespace psa
