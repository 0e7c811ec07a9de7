#pragma once
// Greedy non-maximum suppression of upright boxes by their bird's-eye-view overlap (rotated footprints, exact):
// the detector's last step before boxes are written.
#include <cstddef>
#include <span>
#include <vector>

#include "psa/common/box3d.hpp"

namespace psa {

// Indices of the boxes kept, highest score first (ties: lower index first). A box is dropped when its BEV IoU
// with an already kept box exceeds `iou_threshold`. At most `max_kept` are kept (0 = no limit). Throws
// psa::Error when the spans differ in length or a score is NaN, psa::UsageError for a threshold outside [0, 1].
std::vector<std::size_t> bev_nms(std::span<const Box3D> boxes, std::span<const double> scores, double iou_threshold, std::size_t max_kept = 0);

}  // namespace psa
