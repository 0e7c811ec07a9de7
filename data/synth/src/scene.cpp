#include "psa/synth/scene.hpp"

#include <algorithm>
#include <cmath>

namespace psa::synth {

void SceneObject::update_bounds() {
  lo = {1e300, 1e300, 1e300};
  hi = {-1e300, -1e300, -1e300};
  for (const auto& p : parts) {
    double a[3], b[3];
    local_bounds(p, a, b);
    for (int k = 0; k < 3; ++k) {
      lo[static_cast<std::size_t>(k)] = std::min(lo[static_cast<std::size_t>(k)], a[k]);
      hi[static_cast<std::size_t>(k)] = std::max(hi[static_cast<std::size_t>(k)], b[k]);
    }
  }
  if (parts.empty()) lo = hi = {0, 0, 0};
}

SensorPose Scene::pose_at(double time_s) const {
  SensorPose p;
  p.x = ego.x + ego.speed * time_s * std::cos(ego.yaw);
  p.y = ego.y + ego.speed * time_s * std::sin(ego.yaw);
  p.z = ground.height_at(p.x, p.y) + sensor_height;
  p.yaw = ego.yaw;
  return p;
}

}  // namespace psa::synth
