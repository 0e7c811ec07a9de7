#pragma once
// RANSAC refinement of near ground (the Waymo `refine` step of PSA-SSL's estimate_ground.py): fits
// z = a x + b y + c to low non-ground points near the sensor and relabels points close to that plane as ground.
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::preprocess {

struct PatchworkppParams;
enum class GroundReason : std::uint8_t;

// Updates `reason` in place (non-ground -> ground where the refined plane says so). Deterministic for a
// given params.refine_seed. Returns the number of points relabelled.
std::size_t ransac_refine_ground(const PointCloud& cloud, double sensor_height, const PatchworkppParams& params,
                                 std::vector<GroundReason>& reason);

}  // namespace psa::preprocess
