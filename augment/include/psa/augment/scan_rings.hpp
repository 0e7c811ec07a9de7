#pragma once
// Rings of a KITTI-style .bin that stores no ring channel: the HDL-64E writes its points ring by ring, each ring
// starting just left of straight ahead, so a new ring begins where the azimuth wraps from the fourth quadrant
// back past +x (the same rule data/sensors/sensors.yaml used to estimate the beam table).
#include <cstdint>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::augment {

// One ring index per point, counted from 0 in file order. Returns an empty vector when the count exceeds
// `max_rings` (the cloud is not stored in scan order, e.g. shuffled or merged).
std::vector<std::uint16_t> rings_from_scan_order(const PointCloud& cloud, int max_rings = 64);

}  // namespace psa::augment
