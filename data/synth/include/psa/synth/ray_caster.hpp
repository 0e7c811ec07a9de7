#pragma once
// Renders what a sensor sees of a scene at one instant: one ray per (ring, column), nearest hit wins, so
// occlusion, self-occlusion by the ego vehicle, range limits, detection range, dropout, range noise and
// intensity all follow the sensor model. Points come out ring by ring (ring 0 first), each ring in
// azimuth order starting just left of +x, as in KITTI .bin files.
#include <cstdint>
#include <vector>

#include "psa/common/point_cloud.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/sensor_model.hpp"
#include "psa/synth/random.hpp"
#include "psa/synth/scene.hpp"

namespace psa::synth {

struct RenderParams {
  double reflection_rate = 4e-4;    // share of ground returns that come back mirrored below the ground
  double floating_rate = 3e-5;      // share of rays that return a spurious point in mid-air
  int tile_rings = 4;               // culling tile height in rings (speed only, never changes the output)
  int tile_columns = 32;            // culling tile width in columns
};

struct RenderedFrame {
  PointCloud cloud;                    // x, y, z, intensity, ring; sensor frame
  std::vector<std::uint32_t> labels;   // SemanticKITTI labels (semantic | instance << 16), one per point
  std::vector<data::GtBox> boxes;      // every instance whose centre is within max range, with its point count
  SensorPose pose;                     // where the sensor was, world frame
};

// Renders the scene at `time_s` seconds after the sequence start. All randomness comes from `rng`.
RenderedFrame render_frame(const Scene& scene, const data::SensorModel& sensor, double time_s,
                           const RenderParams& params, Rng& rng);

}  // namespace psa::synth
