#include "psa/common/box_nms.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "psa/common/box_overlap.hpp"
#include "psa/common/error.hpp"

namespace psa {

std::vector<std::size_t> bev_nms(std::span<const Box3D> boxes, std::span<const double> scores, double iou_threshold, std::size_t max_kept) {
  if (boxes.size() != scores.size())
    throw Error("NMS: " + std::to_string(boxes.size()) + " boxes but " + std::to_string(scores.size()) + " scores");
  if (!(iou_threshold >= 0 && iou_threshold <= 1)) throw UsageError("NMS IoU threshold must lie in [0, 1], got " + std::to_string(iou_threshold));
  for (std::size_t i = 0; i < scores.size(); ++i)
    if (std::isnan(scores[i])) throw Error("NMS: score " + std::to_string(i) + " is NaN");
  std::vector<std::size_t> order(boxes.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return scores[a] > scores[b]; });
  // A footprint's circumscribed circle: boxes whose circles do not meet cannot overlap, which skips most pairs.
  const auto radius = [](const Box3D& b) { return 0.5 * std::hypot(b.l, b.w); };
  std::vector<std::size_t> kept;
  for (const std::size_t i : order) {
    if (max_kept > 0 && kept.size() >= max_kept) break;
    bool suppressed = false;
    for (const std::size_t k : kept) {
      const double reach = radius(boxes[i]) + radius(boxes[k]);
      if (std::hypot(boxes[i].cx - boxes[k].cx, boxes[i].cy - boxes[k].cy) >= reach) continue;
      if (bev_iou(boxes[i], boxes[k]) > iou_threshold) {
        suppressed = true;
        break;
      }
    }
    if (!suppressed) kept.push_back(i);
  }
  return kept;
}

}  // namespace psa
