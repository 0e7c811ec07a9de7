#include "psa/synth/primitives.hpp"

#include <algorithm>
#include <cmath>

namespace psa::synth {

PlacedPrimitive place(const Primitive& p, const Placement& where) {
  PlacedPrimitive q;
  q.shape = p.shape;
  const double cw = std::cos(where.yaw), sw = std::sin(where.yaw);
  q.centre_x = where.x + cw * p.cx - sw * p.cy;
  q.centre_y = where.y + sw * p.cx + cw * p.cy;
  q.centre_z = where.z + p.cz;
  const double yaw = where.yaw + p.yaw;
  q.cos_yaw = std::cos(yaw);
  q.sin_yaw = std::sin(yaw);
  // The sensor sits at the origin, so its position relative to the centre is -centre, rotated by -yaw.
  q.ox = -(q.cos_yaw * q.centre_x + q.sin_yaw * q.centre_y);
  q.oy = -(-q.sin_yaw * q.centre_x + q.cos_yaw * q.centre_y);
  q.oz = -q.centre_z;
  q.half_x = p.half_x;
  q.half_y = p.shape == Shape::cylinder ? p.half_x : p.half_y;
  q.half_z = p.half_z;
  q.bound_radius = std::sqrt(q.half_x * q.half_x + q.half_y * q.half_y + q.half_z * q.half_z);
  q.semantic = p.semantic;
  q.reflectivity = p.reflectivity;
  q.porosity = p.porosity;
  q.mean_free_path = p.mean_free_path;
  return q;
}

namespace {

bool intersect_box(const PlacedPrimitive& p, const double d[3], double t_max, Interval& out) {
  const double o[3] = {p.ox, p.oy, p.oz};
  const double h[3] = {p.half_x, p.half_y, p.half_z};
  double t0 = 0, t1 = t_max;
  int axis = -1;
  bool started_inside = true;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (o[k] < -h[k] || o[k] > h[k]) return false;
      continue;
    }
    const double inv = 1.0 / d[k];
    double ta = (-h[k] - o[k]) * inv, tb = (h[k] - o[k]) * inv;
    if (ta > tb) std::swap(ta, tb);
    if (ta > 0) started_inside = false;
    if (ta > t0) {
      t0 = ta;
      axis = k;
    }
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  if (started_inside || axis < 0) return false;
  out.t_enter = t0;
  out.t_exit = t1;
  out.cos_incidence = std::abs(d[axis]);
  return true;
}

bool intersect_ellipsoid(const PlacedPrimitive& p, const double d[3], double t_max, Interval& out) {
  // Scale space so the ellipsoid becomes the unit sphere; t is preserved along the scaled ray.
  const double ix = 1.0 / p.half_x, iy = 1.0 / p.half_y, iz = 1.0 / p.half_z;
  const double ox = p.ox * ix, oy = p.oy * iy, oz = p.oz * iz;
  const double ex = d[0] * ix, ey = d[1] * iy, ez = d[2] * iz;
  const double a = ex * ex + ey * ey + ez * ez;
  const double b = ox * ex + oy * ey + oz * ez;
  const double c = ox * ox + oy * oy + oz * oz - 1.0;
  if (c <= 0) return false;  // origin inside
  const double disc = b * b - a * c;
  if (disc <= 0) return false;
  const double s = std::sqrt(disc);
  const double t0 = (-b - s) / a, t1 = (-b + s) / a;
  if (t0 <= 0 || t0 >= t_max) return false;
  out.t_enter = t0;
  out.t_exit = t1;
  // Normal of the ellipsoid at the hit is the gradient (x/a^2, y/b^2, z/c^2).
  const double hx = (ox + t0 * ex) * ix, hy = (oy + t0 * ey) * iy, hz = (oz + t0 * ez) * iz;
  const double n = std::sqrt(hx * hx + hy * hy + hz * hz);
  out.cos_incidence = n > 0 ? std::abs(hx * d[0] + hy * d[1] + hz * d[2]) / n : 1.0;
  return true;
}

bool intersect_cylinder(const PlacedPrimitive& p, const double d[3], double t_max, Interval& out) {
  const double r = p.half_x;
  const double a = d[0] * d[0] + d[1] * d[1];
  const double b = p.ox * d[0] + p.oy * d[1];
  const double c = p.ox * p.ox + p.oy * p.oy - r * r;
  double t0 = 0, t1 = t_max;
  bool side_entry = false;
  if (a < 1e-14) {
    if (c > 0) return false;
  } else {
    const double disc = b * b - a * c;
    if (disc <= 0) return false;
    const double s = std::sqrt(disc);
    const double ta = (-b - s) / a, tb = (-b + s) / a;
    if (ta > t0) {
      t0 = ta;
      side_entry = true;
    }
    t1 = std::min(t1, tb);
  }
  // Caps: the slab |z| <= half_z.
  bool cap_entry = false;
  if (std::abs(d[2]) < 1e-12) {
    if (std::abs(p.oz) > p.half_z) return false;
  } else {
    double za = (-p.half_z - p.oz) / d[2], zb = (p.half_z - p.oz) / d[2];
    if (za > zb) std::swap(za, zb);
    if (za > t0) {
      t0 = za;
      cap_entry = true;
      side_entry = false;
    }
    t1 = std::min(t1, zb);
  }
  if (t0 >= t1 || t0 <= 0 || (!side_entry && !cap_entry)) return false;
  out.t_enter = t0;
  out.t_exit = t1;
  if (cap_entry) {
    out.cos_incidence = std::abs(d[2]);
  } else {
    const double hx = p.ox + t0 * d[0], hy = p.oy + t0 * d[1];
    out.cos_incidence = std::abs(hx * d[0] + hy * d[1]) / r;
  }
  return true;
}

}  // namespace

bool intersect(const PlacedPrimitive& p, double dx, double dy, double dz, double t_max, Interval& out) {
  const double d[3] = {p.cos_yaw * dx + p.sin_yaw * dy, -p.sin_yaw * dx + p.cos_yaw * dy, dz};
  switch (p.shape) {
    case Shape::box: return intersect_box(p, d, t_max, out);
    case Shape::ellipsoid: return intersect_ellipsoid(p, d, t_max, out);
    case Shape::cylinder: return intersect_cylinder(p, d, t_max, out);
  }
  return false;
}

void local_bounds(const Primitive& p, double lo[3], double hi[3]) {
  const double hy = p.shape == Shape::cylinder ? p.half_x : p.half_y;
  double ex, ey;
  if (p.shape == Shape::box) {
    const double c = std::abs(std::cos(p.yaw)), s = std::abs(std::sin(p.yaw));
    ex = c * p.half_x + s * hy;
    ey = s * p.half_x + c * hy;
  } else if (p.shape == Shape::cylinder) {
    ex = ey = p.half_x;
  } else {
    // An ellipsoid rotated about z: the extent along x is sqrt((a cos)^2 + (b sin)^2).
    const double c = std::cos(p.yaw), s = std::sin(p.yaw);
    ex = std::sqrt(p.half_x * p.half_x * c * c + hy * hy * s * s);
    ey = std::sqrt(p.half_x * p.half_x * s * s + hy * hy * c * c);
  }
  lo[0] = p.cx - ex;
  hi[0] = p.cx + ex;
  lo[1] = p.cy - ey;
  hi[1] = p.cy + ey;
  lo[2] = p.cz - p.half_z;
  hi[2] = p.cz + p.half_z;
}

}  // namespace psa::synth
