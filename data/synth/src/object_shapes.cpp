#include "psa/synth/object_shapes.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "psa/synth/semantic_ids.hpp"

namespace psa::synth {
namespace {

// A box given by its centre and full sizes.
Primitive box(double cx, double cy, double cz, double lx, double ly, double lz, std::uint16_t sem, double refl) {
  Primitive p;
  p.shape = Shape::box;
  p.cx = cx;
  p.cy = cy;
  p.cz = cz;
  p.half_x = lx / 2;
  p.half_y = ly / 2;
  p.half_z = lz / 2;
  p.semantic = sem;
  p.reflectivity = static_cast<float>(refl);
  return p;
}

// A vertical cylinder standing from z0 to z1.
Primitive cylinder(double cx, double cy, double z0, double z1, double radius, std::uint16_t sem, double refl) {
  Primitive p;
  p.shape = Shape::cylinder;
  p.cx = cx;
  p.cy = cy;
  p.cz = (z0 + z1) / 2;
  p.half_x = p.half_y = radius;
  p.half_z = (z1 - z0) / 2;
  p.semantic = sem;
  p.reflectivity = static_cast<float>(refl);
  return p;
}

Primitive ellipsoid(double cx, double cy, double cz, double rx, double ry, double rz, std::uint16_t sem, double refl) {
  Primitive p;
  p.shape = Shape::ellipsoid;
  p.cx = cx;
  p.cy = cy;
  p.cz = cz;
  p.half_x = rx;
  p.half_y = ry;
  p.half_z = rz;
  p.semantic = sem;
  p.reflectivity = static_cast<float>(refl);
  return p;
}

double clipped(Rng& rng, double mean, double sd, double lo, double hi) {
  return std::clamp(rng.normal(mean, sd), lo, hi);
}

// Car paint: mostly dark or mid-grey with some bright (white/silver) cars, as LiDAR remission sees them.
double paint(Rng& rng) { return rng.chance(0.25) ? rng.uniform(0.3, 0.6) : rng.uniform(0.04, 0.2); }

void add_wheels(SceneObject& o, double axle_front, double axle_rear, double half_track, double diameter,
                std::uint16_t sem) {
  for (double x : {axle_front, axle_rear})
    for (double s : {-1.0, 1.0})
      o.parts.push_back(box(x, s * half_track, diameter / 2, diameter, 0.24, diameter, sem, 0.05));
}

SceneObject finish(SceneObject o, const char* name, std::uint16_t label) {
  o.name = name;
  o.label = label;
  o.update_bounds();
  return o;
}

}  // namespace

SceneObject make_car(Rng& rng) {
  const double l = clipped(rng, 4.2, 0.4, 3.4, 5.2), w = clipped(rng, 1.75, 0.1, 1.55, 2.0);
  const double h = clipped(rng, 1.5, 0.12, 1.3, 1.9);
  const double refl = paint(rng);
  const double wheel = clipped(rng, 0.64, 0.04, 0.55, 0.75);
  const double belt = h * rng.uniform(0.55, 0.65);
  SceneObject o;
  add_wheels(o, l / 2 - 0.8, -l / 2 + 0.8, w / 2 - 0.14, wheel, semantic::car);
  // Lower body from above the sills to the belt line, full length and width.
  const double sill = 0.28;
  o.parts.push_back(box(0, 0, (sill + belt) / 2, l, w, belt - sill, semantic::car, refl));
  // Cabin in two tiers, shorter on top, so the roof line slopes like windscreens do.
  const double cabin_l = l * rng.uniform(0.5, 0.62), shift = -l * rng.uniform(0.02, 0.08);
  const double mid = belt + (h - belt) * 0.55;
  o.parts.push_back(box(shift, 0, (belt + mid) / 2, cabin_l, w * 0.92, mid - belt, semantic::car, refl * 0.6));
  o.parts.push_back(box(shift - 0.05 * l, 0, (mid + h) / 2, cabin_l * 0.78, w * 0.86, h - mid, semantic::car, refl * 0.8));
  return finish(std::move(o), "car", semantic::car);
}

SceneObject make_truck(Rng& rng) {
  const bool van = rng.chance(0.35);
  const double l = van ? rng.uniform(5.0, 6.2) : rng.uniform(6.5, 10.0);
  const double w = van ? rng.uniform(1.9, 2.1) : rng.uniform(2.3, 2.55);
  const double h = van ? rng.uniform(2.2, 2.7) : rng.uniform(2.8, 3.8);
  const double refl = rng.uniform(0.2, 0.8);
  const double wheel = van ? 0.7 : 1.0;
  const double cab_l = van ? 1.6 : 2.2;
  SceneObject o;
  add_wheels(o, l / 2 - cab_l / 2 - 0.2, -l / 2 + 1.3, w / 2 - 0.15, wheel, semantic::truck);
  if (!van) add_wheels(o, -l / 2 + 1.3 + wheel * 1.1, -l / 2 + 1.3 + wheel * 1.1, w / 2 - 0.15, wheel, semantic::truck);
  // Cab at the front, lower than the cargo box.
  const double cab_h = h * rng.uniform(0.75, 0.9);
  o.parts.push_back(box(l / 2 - cab_l / 2, 0, (0.45 + cab_h) / 2, cab_l, w * 0.96, cab_h - 0.45, semantic::truck, refl));
  const double cargo_l = l - cab_l - 0.15;
  o.parts.push_back(box(-l / 2 + cargo_l / 2, 0, (0.85 + h) / 2, cargo_l, w, h - 0.85, semantic::truck, refl * 0.9));
  return finish(std::move(o), "truck", semantic::truck);
}

SceneObject make_bus(Rng& rng) {
  const double l = rng.uniform(10.5, 12.5), w = rng.uniform(2.45, 2.55), h = rng.uniform(2.9, 3.3);
  const double refl = rng.uniform(0.3, 0.8);
  SceneObject o;
  add_wheels(o, l / 2 - 2.6, -l / 2 + 3.0, w / 2 - 0.15, 1.0, semantic::bus);
  o.parts.push_back(box(0, 0, (0.35 + h) / 2, l, w, h - 0.35, semantic::bus, refl));
  // Window band: glass returns weakly.
  o.parts.push_back(box(0, 0, h * 0.7, l * 0.96, w + 0.02, h * 0.3, semantic::bus, 0.06));
  return finish(std::move(o), "bus", semantic::bus);
}

SceneObject make_pedestrian(Rng& rng) {
  const bool child = rng.chance(0.1);
  const double H = child ? rng.uniform(1.1, 1.4) : clipped(rng, 1.72, 0.09, 1.5, 1.95);
  const double refl = rng.uniform(0.15, 0.6);
  const double stride = rng.chance(0.5) ? rng.uniform(0.15, 0.35) : 0.0;  // half the step length when walking
  const double hip = 0.5 * H;
  SceneObject o;
  for (double s : {-1.0, 1.0}) {
    o.parts.push_back(cylinder(s * stride, s * 0.1, 0.0, hip, 0.065 * H / 1.72, semantic::person, refl));
    // Arms hang beside the torso, swinging opposite to the legs.
    o.parts.push_back(cylinder(-s * stride * 0.6, s * 0.23 * H / 1.72, 0.47 * H, 0.8 * H, 0.04, semantic::person, refl));
  }
  o.parts.push_back(ellipsoid(0, 0, 0.64 * H, 0.12 * H / 1.72, 0.2 * H / 1.72, 0.17 * H, semantic::person, refl));
  const double head = 0.1 * H / 1.72;
  o.parts.push_back(ellipsoid(0.01, 0, H - head * 1.15, head, head * 0.85, head * 1.15, semantic::person, 0.2));
  return finish(std::move(o), "person", semantic::person);
}

SceneObject make_cyclist(Rng& rng) {
  const double wheel = rng.uniform(0.62, 0.7), base = rng.uniform(1.0, 1.1);
  const double H = clipped(rng, 1.75, 0.08, 1.55, 1.95);
  const double refl = rng.uniform(0.15, 0.6);
  SceneObject o;
  for (double x : {base / 2, -base / 2}) o.parts.push_back(box(x, 0, wheel / 2, wheel, 0.05, wheel, semantic::bicyclist, 0.1));
  o.parts.push_back(box(0, 0, wheel * 0.75, base * 0.8, 0.06, wheel * 0.5, semantic::bicyclist, 0.3));  // frame
  o.parts.push_back(box(base / 2 - 0.1, 0, wheel + 0.35, 0.08, 0.55, 0.06, semantic::bicyclist, 0.3));  // handlebar
  // Rider: legs down to the pedals, torso leaning forward, head.
  for (double s : {-1.0, 1.0}) o.parts.push_back(cylinder(-0.05, s * 0.12, 0.3, 0.95, 0.07, semantic::bicyclist, refl));
  o.parts.push_back(ellipsoid(0.1, 0, H * 0.68, 0.22, 0.2, 0.28, semantic::bicyclist, refl));
  o.parts.push_back(ellipsoid(0.3, 0, H - 0.11, 0.1, 0.09, 0.11, semantic::bicyclist, 0.2));
  return finish(std::move(o), "bicyclist", semantic::bicyclist);
}

SceneObject make_bicycle(Rng& rng) {
  const double wheel = rng.uniform(0.6, 0.7), base = rng.uniform(1.0, 1.1);
  SceneObject o;
  for (double x : {base / 2, -base / 2}) o.parts.push_back(box(x, 0, wheel / 2, wheel, 0.05, wheel, semantic::bicycle, 0.1));
  o.parts.push_back(box(0, 0, wheel * 0.75, base * 0.8, 0.06, wheel * 0.5, semantic::bicycle, 0.35));
  o.parts.push_back(box(base / 2 - 0.1, 0, wheel + 0.3, 0.08, 0.55, 0.06, semantic::bicycle, 0.35));
  o.parts.push_back(box(-0.15, 0, wheel + 0.2, 0.25, 0.12, 0.06, semantic::bicycle, 0.1));  // saddle
  return finish(std::move(o), "bicycle", semantic::bicycle);
}

SceneObject make_tree(Rng& rng) {
  const double trunk_r = rng.uniform(0.1, 0.3), crown_base = rng.chance(0.4) ? rng.uniform(0.8, 1.8) : rng.uniform(1.8, 3.5);
  const double crown_r = rng.uniform(1.3, 3.5), crown_h = crown_r * rng.uniform(0.8, 1.4);
  SceneObject o;
  o.parts.push_back(cylinder(0, 0, 0, crown_base + crown_h * 0.6, trunk_r, semantic::trunk, rng.uniform(0.25, 0.38)));
  // The crown is a few overlapping blobs, each a noisy volume that rays penetrate a random depth into.
  const int blobs = rng.between(1, 4);
  const double mfp = rng.uniform(0.25, 0.6);
  for (int i = 0; i < blobs; ++i) {
    const double a = rng.uniform(0, 2 * std::numbers::pi), off = i == 0 ? 0.0 : crown_r * rng.uniform(0.2, 0.5);
    const double r = crown_r * (i == 0 ? 1.0 : rng.uniform(0.5, 0.8));
    const double rz = crown_h / 2 * (i == 0 ? 1.0 : rng.uniform(0.6, 0.9));
    Primitive p = ellipsoid(off * std::cos(a), off * std::sin(a), crown_base + crown_h / 2 + rng.uniform(-0.3, 0.3) * rz,
                            r, r * rng.uniform(0.8, 1.0), rz, semantic::vegetation, rng.uniform(0.28, 0.4));
    p.mean_free_path = static_cast<float>(mfp);
    o.parts.push_back(p);
  }
  return finish(std::move(o), "tree", semantic::vegetation);
}

SceneObject make_pole(Rng& rng) {
  const bool light = rng.chance(0.5);
  const double h = light ? rng.uniform(6.0, 9.0) : rng.uniform(2.5, 5.0);
  const double r = light ? rng.uniform(0.08, 0.15) : rng.uniform(0.04, 0.1);
  SceneObject o;
  o.parts.push_back(cylinder(0, 0, 0, h, r, semantic::pole, rng.uniform(0.15, 0.35)));
  if (light) {
    // The arm reaches over the road (object -y points at the road in the generator's convention).
    const double arm = rng.uniform(1.0, 2.5);
    o.parts.push_back(box(0, -arm / 2, h - 0.1, 0.12, arm, 0.12, semantic::pole, 0.4));
    o.parts.push_back(box(0, -arm, h - 0.25, 0.35, 0.6, 0.2, semantic::pole, 0.5));
  }
  return finish(std::move(o), "pole", semantic::pole);
}

SceneObject make_traffic_sign(Rng& rng) {
  const double h = rng.uniform(2.2, 3.2), r = rng.uniform(0.03, 0.05);
  const double size = rng.uniform(0.55, 0.9);
  SceneObject o;
  o.parts.push_back(cylinder(0, 0, 0, h, r, semantic::pole, 0.4));
  // The plate faces the road (along the object's x axis), mounted at the top.
  o.parts.push_back(box(r + 0.02, 0, h - size / 2, 0.03, size, size, semantic::traffic_sign, rng.uniform(0.4, 0.7)));
  if (rng.chance(0.3))
    o.parts.push_back(box(r + 0.02, 0, h - size - 0.35, 0.03, size * 0.8, 0.3, semantic::traffic_sign, 0.55));
  return finish(std::move(o), "traffic-sign", semantic::traffic_sign);
}

SceneObject make_bush(Rng& rng) {
  const double r = rng.uniform(0.4, 1.4), rz = r * rng.uniform(0.5, 0.9);
  SceneObject o;
  Primitive p = ellipsoid(0, 0, rz * 0.8, r, r * rng.uniform(0.7, 1.0), rz, semantic::vegetation, rng.uniform(0.28, 0.4));
  p.mean_free_path = static_cast<float>(rng.uniform(0.1, 0.3));
  o.parts.push_back(p);
  return finish(std::move(o), "vegetation", semantic::vegetation);
}

SceneObject make_building(Rng& rng, double length, double depth, double height) {
  const double refl = rng.uniform(0.25, 0.6);
  SceneObject o;
  // The front face is at local y = -depth/2 (the generator turns it towards the street); foundations go
  // 0.5 m into the ground so sloped ground never shows a gap under the wall.
  o.parts.push_back(box(0, 0, (height - 0.5) / 2, length, depth, height + 0.5, semantic::building, refl));
  // Facade relief: pillars, balconies or shop fronts break up the flat wall.
  const int floors = std::max(1, static_cast<int>(height / 3.0));
  if (rng.chance(0.4) && floors > 1) {
    const double bal_depth = rng.uniform(0.8, 1.4);
    for (int f = 1; f < floors; ++f)
      for (double x = -length / 2 + 2.0; x + 3.0 < length / 2; x += rng.uniform(4.0, 7.0))
        if (rng.chance(0.6))
          o.parts.push_back(box(x + 1.5, -depth / 2 - bal_depth / 2, f * 3.0 + 0.5, 3.0, bal_depth, 1.0,
                                semantic::building, refl * 0.8));
  } else if (rng.chance(0.5)) {
    for (double x = -length / 2 + 0.3; x < length / 2; x += rng.uniform(3.0, 6.0))
      o.parts.push_back(box(x, -depth / 2 - 0.2, (height - 0.5) / 2, 0.5, 0.4, height + 0.5, semantic::building, refl * 1.1));
  }
  return finish(std::move(o), "building", semantic::building);
}

SceneObject make_hedge(Rng& rng, double length) {
  const double h = rng.uniform(0.8, 2.0), d = rng.uniform(0.6, 1.2);
  SceneObject o;
  Primitive p = box(0, 0, h / 2, length, d, h, semantic::vegetation, rng.uniform(0.28, 0.4));
  p.mean_free_path = static_cast<float>(rng.uniform(0.08, 0.2));
  o.parts.push_back(p);
  return finish(std::move(o), "vegetation", semantic::vegetation);
}

SceneObject make_fence(Rng& rng, double length) {
  const double h = rng.uniform(1.0, 2.0);
  SceneObject o;
  Primitive mesh = box(0, 0, h / 2, length, 0.05, h, semantic::fence, rng.uniform(0.3, 0.6));
  mesh.porosity = static_cast<float>(rng.uniform(0.3, 0.7));
  o.parts.push_back(mesh);
  for (double x = -length / 2; x <= length / 2; x += 2.5) o.parts.push_back(cylinder(x, 0, 0, h + 0.05, 0.04, semantic::fence, 0.5));
  return finish(std::move(o), "fence", semantic::fence);
}

SceneObject make_wall(Rng& rng, double length) {
  const double h = rng.uniform(0.8, 2.5), d = rng.uniform(0.2, 0.4);
  SceneObject o;
  o.parts.push_back(box(0, 0, (h - 0.3) / 2, length, d, h + 0.3, semantic::other_structure, rng.uniform(0.2, 0.5)));
  return finish(std::move(o), "other-structure", semantic::other_structure);
}

void set_moving(SceneObject& object, double speed_mps) {
  object.vx = speed_mps * std::cos(object.yaw);
  object.vy = speed_mps * std::sin(object.yaw);
  object.label = semantic::moving_variant(object.label);
  for (auto& p : object.parts) p.semantic = semantic::moving_variant(p.semantic);
}

}  // namespace psa::synth
