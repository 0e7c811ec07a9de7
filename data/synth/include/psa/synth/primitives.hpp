#pragma once
// The solid and volumetric shapes scenes are built from, and ray intersection against them.
// A Primitive is described in its object's frame; place() puts it into the sensor frame for one frame,
// precomputing what every ray from the sensor origin shares, so intersect() costs a few multiplies.
#include <cstdint>

namespace psa::synth {

enum class Shape : std::uint8_t {
  box,       // oriented box (rotated about z)
  cylinder,  // vertical cylinder with flat caps; half_x is the radius
  ellipsoid  // axis-aligned in its own yawed frame
};

struct Primitive {
  Shape shape = Shape::box;                   // geometry kind
  double cx = 0, cy = 0, cz = 0;              // centre in the object frame, metres
  double half_x = 0, half_y = 0, half_z = 0;  // half extents, metres (cylinder: radius, radius, half height)
  double yaw = 0;                             // rotation about z relative to the object frame, radians
  std::uint16_t semantic = 0;                 // raw SemanticKITTI class of the points it returns
  float reflectivity = 0.3f;                  // diffuse reflectivity 0-1 (intensity and detection range)
  float porosity = 0;                         // chance a ray passes through the surface (fences, foliage)
  float mean_free_path = 0;                   // > 0 makes it a noisy volume: rays stop after an exponential
                                              // depth with this mean (metres) or pass through (canopies)
};

// Where an object stands in the sensor frame for one frame.
struct Placement {
  double x = 0, y = 0, z = 0;  // object origin in the sensor frame, metres
  double yaw = 0;              // object heading in the sensor frame, radians
};

// A primitive in the sensor frame, ready for rays from the sensor origin.
struct PlacedPrimitive {
  Shape shape = Shape::box;
  double ox = 0, oy = 0, oz = 0;  // the sensor origin expressed in the primitive's frame
  double cos_yaw = 1, sin_yaw = 0;  // rotation sensor frame -> primitive frame is by -yaw
  double half_x = 0, half_y = 0, half_z = 0;
  double bound_radius = 0;        // radius of a sphere around the centre containing the shape
  double centre_x = 0, centre_y = 0, centre_z = 0;  // centre in the sensor frame
  std::uint16_t semantic = 0;
  std::uint16_t instance = 0;
  std::uint32_t object = 0;       // index of the owning scene object
  float reflectivity = 0.3f;
  float porosity = 0;
  float mean_free_path = 0;
};

PlacedPrimitive place(const Primitive& p, const Placement& where);

// Entry/exit of a ray from the sensor origin along the unit direction (dx, dy, dz).
struct Interval {
  double t_enter = 0;       // distance at which the ray enters the shape
  double t_exit = 0;        // distance at which it leaves
  double cos_incidence = 1; // |cos| of the angle between the ray and the surface normal at entry
};

// True if the ray meets the shape at some t_enter in (0, t_max); the origin inside a shape never counts.
bool intersect(const PlacedPrimitive& p, double dx, double dy, double dz, double t_max, Interval& out);

// Axis-aligned bounds of the primitive in its object's frame.
void local_bounds(const Primitive& p, double lo[3], double hi[3]);

}  // namespace psa::synth
