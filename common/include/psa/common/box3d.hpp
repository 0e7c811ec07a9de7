#pragma once
// Upright 3-D box in the sensor frame: centre, size and heading about +z.
#include <array>

namespace psa {

struct Box3D {
  double cx = 0, cy = 0, cz = 0;  // geometric centre, metres
  double l = 0;                   // length along the heading (local +x), metres
  double w = 0;                   // width (local +y), metres
  double h = 0;                   // height (z extent), metres
  double yaw = 0;                 // heading about +z from +x, radians

  double volume() const { return l * w * h; }
  // True if (px, py, pz) lies inside the box grown by `margin` metres on every side.
  bool contains(double px, double py, double pz, double margin = 0.0) const;
  // The four BEV corners, counter-clockwise, starting at (+l/2, +w/2) in the box frame.
  std::array<std::array<double, 2>, 4> bev_corners() const;
};

// Wraps an angle to [-pi, pi).
double wrap_angle(double a);

}  // namespace psa
