#pragma once
// Per-frame statistics used to compare synthetic frames with real KITTI frames (scripts/synth_stats.sh) and
// to check the generator in tests: point count, ground share, per-ring counts, separable objects, ranges.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::synth {

// Ring index of each point of a cloud stored ring by ring in azimuth order (KITTI .bin files, psa-synth):
// a new ring starts where the azimuth crosses from the fourth quadrant back past +x after having passed
// behind the sensor. Returns one entry per point.
std::vector<std::uint16_t> estimate_rings(const PointCloud& cloud);

struct FrameStats {
  std::size_t points = 0;                 // points in the frame
  double ground_share = 0;                // share with one of the six ground classes (needs labels)
  std::size_t instances = 0;              // distinct non-zero instance ids with >= 20 points (needs labels)
  std::size_t clusters = 0;               // connected groups (0.4 m voxels) of >= 20 non-ground points
  std::size_t rings = 0;                  // rings found by estimate_rings (or the ring channel)
  std::size_t ring_min = 0, ring_median = 0, ring_max = 0;  // points per ring
  double range_median = 0, range_p99 = 0; // metres
  double mean_intensity = 0;              // divided by the intensity scale given
  double share_vehicle = 0, share_building = 0, share_vegetation = 0, share_person = 0;  // (needs labels)
};

// `labels` may be null (no label-based statistics); `intensity_scale` normalises intensity to 0-1.
FrameStats compute_frame_stats(const PointCloud& cloud, const std::vector<std::uint32_t>* labels,
                               double intensity_scale = 1.0);

}  // namespace psa::synth
