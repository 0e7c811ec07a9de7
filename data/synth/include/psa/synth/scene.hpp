#pragma once
// A synthetic street scene in world coordinates: the ground layout, every object (static or moving at a
// constant velocity) built from primitives, and the ego vehicle's straight drive through it.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "psa/synth/ground.hpp"
#include "psa/synth/primitives.hpp"

namespace psa::synth {

struct SceneObject {
  std::string name;               // class name for the box files ("car", "tree", "building", ...)
  std::uint16_t label = 0;        // raw SemanticKITTI id of the box (moving variants for moving objects)
  std::uint16_t instance = 0;     // per-sequence instance id; 0 = "stuff" (no box, SemanticKITTI instance 0)
  double x = 0, y = 0;            // origin (footprint centre) at time 0, world, metres
  double z_offset = 0;            // origin height above the ground under it, metres (< 0 sinks foundations)
  double yaw = 0;                 // heading about +z, world, radians
  double vx = 0, vy = 0;          // constant velocity, world, m/s
  std::vector<Primitive> parts;   // shape, in the object frame (x forward, z up from the ground contact)
  std::array<double, 3> lo{}, hi{};  // bounds of the parts in the object frame (the GT box)

  bool moving() const { return vx != 0 || vy != 0; }
  // Recomputes lo/hi from the parts; call after editing parts.
  void update_bounds();
};

// The ego vehicle drives straight at a constant speed; the sensor sits height_m above the ground under it.
struct EgoMotion {
  double x = 0, y = 0;   // position at time 0, world, metres
  double yaw = 0;        // heading, world, radians
  double speed = 0;      // m/s
};

// The sensor pose for one frame (world frame).
struct SensorPose {
  double x = 0, y = 0, z = 0;  // sensor origin, metres
  double yaw = 0;              // heading, radians
};

struct Scene {
  GroundLayout ground;
  std::vector<SceneObject> objects;
  EgoMotion ego;
  double sensor_height = 1.73;  // metres above the ground under the ego vehicle

  SensorPose pose_at(double time_s) const;
};

}  // namespace psa::synth
