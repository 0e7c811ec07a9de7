#include "psa/augment/scan_rings.hpp"

#include <cmath>

namespace psa::augment {

std::vector<std::uint16_t> rings_from_scan_order(const PointCloud& cloud, int max_rings) {
  std::vector<std::uint16_t> rings(cloud.size(), 0);
  int ring = 0;
  double previous = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const double azimuth = std::atan2(cloud.y[i], cloud.x[i]);
    // Only a small step across +x is a wrap; a jump across -x (from +pi to -pi) is not.
    if (i > 0 && previous < 0 && azimuth >= 0 && azimuth - previous < 1.0) ++ring;
    if (ring >= max_rings) return {};
    rings[i] = static_cast<std::uint16_t>(ring);
    previous = azimuth;
  }
  return rings;
}

}  // namespace psa::augment
