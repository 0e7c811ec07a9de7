#include "psa/synth/scene_generator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "psa/common/error.hpp"
#include "psa/synth/object_shapes.hpp"
#include "psa/synth/semantic_ids.hpp"

namespace psa::synth {
namespace {

constexpr double kPi = std::numbers::pi;

// The cross-section of one side of the street, distances from the street centre line (metres).
struct SideProfile {
  int lanes = 1;            // driving lanes on this side
  double road = 3.5;        // road edge (lanes), metres from the centre line
  double parking = 0;       // width of the parking strip beyond the lanes (0 = none)
  double curb_height = 0.12;  // height of the curb and sidewalk above the road
  double sidewalk = 3.0;    // sidewalk width beyond the curb
  double verge = 3.0;       // verge (terrain / other ground) width beyond the sidewalk
  double curb() const { return road + parking; }
  double sidewalk_end() const { return curb() + sidewalk; }
  double verge_end() const { return sidewalk_end() + verge; }
};

// A side street crossing at [x0, x1] on one side (or both).
struct SideStreet {
  double x0 = 0, x1 = 0;
  int side = 0;  // +1 left (y > 0), -1 right, 0 both
  bool covers(double x, int s) const { return x > x0 && x < x1 && (side == 0 || side == s); }
};

// Footprints of static things already placed, so new ones do not overlap them.
struct Footprints {
  struct Disc {
    double x, y, r;
  };
  std::vector<Disc> discs;
  bool free(double x, double y, double r) const {
    for (const auto& d : discs)
      if (std::hypot(d.x - x, d.y - y) < d.r + r) return false;
    return true;
  }
  void add(double x, double y, double r) { discs.push_back({x, y, r}); }
};

class Builder {
 public:
  Builder(const SceneParams& p, const data::SensorModel& sensor, int frames, Rng& rng)
      : p_(p), sensor_(sensor), frames_(frames), rng_(rng) {}

  Scene build() {
    choose_profile();
    choose_ego();
    choose_side_streets();
    build_ground();
    place_buildings();
    place_street_ends();
    place_street_furniture();
    place_vegetation();
    place_parked_vehicles();
    place_moving_vehicles();
    place_cyclists();
    place_pedestrians();
    place_bicycle_racks();
    return std::move(scene_);
  }

 private:
  const SideProfile& side(int s) const { return s > 0 ? left_ : right_; }
  bool in_side_street(double x, int s, double margin = 0) const {
    for (const auto& st : streets_)
      if ((st.side == 0 || st.side == s) && x > st.x0 - margin && x < st.x1 + margin) return true;
    return false;
  }
  double duration() const { return frames_ > 1 ? (frames_ - 1) / sensor_.frame_rate_hz : 0.0; }

  void choose_profile() {
    lane_width_ = rng_.uniform(3.0, 3.6);
    for (int s : {-1, 1}) {
      SideProfile& sp = s > 0 ? left_ : right_;
      sp.lanes = rng_.chance(0.35) ? 2 : 1;
      sp.road = sp.lanes * lane_width_ + rng_.uniform(0.2, 0.5);
      sp.parking = rng_.chance(0.85) ? rng_.uniform(2.0, 2.5) : 0.0;
      sp.curb_height = rng_.uniform(0.1, 0.18);
      sp.sidewalk = rng_.uniform(1.8, 4.5);
      sp.verge = rng_.chance(0.75) ? rng_.uniform(1.0, 5.0) : 0.3;
    }
  }

  void choose_ego() {
    scene_.sensor_height = sensor_.height_m;
    const double speed = rng_.uniform(p_.ego_speed_min, p_.ego_speed_max);
    // Right-hand traffic: the ego drives +x in one of the right-side lanes.
    const int lane = right_.lanes > 1 ? rng_.below(right_.lanes) : 0;
    scene_.ego = {0.0, -(lane + 0.5) * lane_width_ + rng_.uniform(-0.2, 0.2), 0.0, speed};
    travel_ = speed * duration();
    reach_ = sensor_.max_range_m + 15.0;
    x_min_ = -reach_;
    x_max_ = travel_ + reach_;
  }

  void choose_side_streets() {
    if (!rng_.chance(p_.side_street_probability)) return;
    const int count = rng_.chance(0.3) ? 2 : 1;
    for (int i = 0; i < count; ++i) {
      SideStreet st;
      const double w = rng_.uniform(7.0, 12.0);
      st.x0 = rng_.uniform(-60.0, travel_ + 60.0);
      st.x1 = st.x0 + w;
      st.side = rng_.chance(0.5) ? 0 : (rng_.chance(0.5) ? 1 : -1);
      bool clash = false;
      for (const auto& o : streets_) clash |= st.x0 < o.x1 + 30 && st.x1 > o.x0 - 30;
      if (!clash) streets_.push_back(st);
    }
  }

  // The ground: a gently sloped and crowned base surface, cut into cells by verge segments along x and by the
  // street profile across y (road, parking, curb, sidewalk, verge, yard), with lane markings on the road.
  void build_ground() {
    const GroundSurface base = draw_base_surface();
    std::vector<double> xs = segment_breaks_x();
    std::vector<double> ys = profile_breaks_y();
    std::vector<GroundCell> cells = ground_cells(xs, ys);
    std::vector<LaneLine> lanes = lane_lines();
    scene_.ground = GroundLayout(base, std::move(xs), std::move(ys), std::move(cells), std::move(lanes));
  }

  GroundSurface draw_base_surface() {
    GroundSurface base;
    base.slope_x = rng_.uniform(-p_.max_slope, p_.max_slope);
    base.slope_y = rng_.uniform(-p_.max_cross_slope, p_.max_cross_slope);
    base.curve_x = rng_.uniform(-p_.max_curvature, p_.max_curvature);
    base.curve_y = -rng_.uniform(0.0, 4e-4);  // crowned road: drains to the sides
    // Place the base so the ground is at z = 0 under the ego's start.
    base.z0 = 0;
    base.z0 = -base.height(scene_.ego.x, scene_.ego.y);
    return base;
  }

  // Along x: verge segments of varying kind, plus side street edges.
  std::vector<double> segment_breaks_x() {
    std::vector<double> xs;
    for (double x = x_min_; x < x_max_;) {
      x += rng_.uniform(15.0, 50.0);
      if (x < x_max_) xs.push_back(x);
    }
    for (const auto& st : streets_) {
      xs.push_back(st.x0);
      xs.push_back(st.x1);
    }
    std::sort(xs.begin(), xs.end());
    xs.erase(std::unique(xs.begin(), xs.end(), [](double a, double b) { return std::abs(a - b) < 0.05; }), xs.end());
    return xs;
  }

  // Along y, from the right (negative) outwards-in to the left: verge end, sidewalk end, curb, road edge.
  std::vector<double> profile_breaks_y() const {
    std::vector<double> ys;
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      std::vector<double> v = {sp.verge_end(), sp.sidewalk_end(), sp.curb()};
      if (sp.parking > 0) v.push_back(sp.road);
      for (double d : v) ys.push_back(s * d);
    }
    std::sort(ys.begin(), ys.end());
    return ys;
  }

  // The surface of one verge or yard segment.
  struct VergeKind {
    std::uint16_t semantic;
    double offset;  // height above the road, metres
    float refl;
  };
  VergeKind draw_verge(const SideProfile& sp) {
    const double u = rng_.uniform();
    if (u < 0.6)
      return VergeKind{semantic::terrain, sp.curb_height + rng_.uniform(-0.04, 0.1),
                       static_cast<float>(rng_.uniform(0.27, 0.37))};
    if (u < 0.8)
      return VergeKind{semantic::other_ground, sp.curb_height + rng_.uniform(-0.02, 0.02),
                       static_cast<float>(rng_.uniform(0.2, 0.32))};
    return VergeKind{semantic::sidewalk, sp.curb_height, static_cast<float>(rng_.uniform(0.25, 0.35))};
  }

  std::vector<GroundCell> ground_cells(const std::vector<double>& xs, const std::vector<double>& ys) {
    // The kind of each verge segment, drawn per x cell and side.
    const std::size_t nx = xs.size() + 1, ny = ys.size() + 1;
    std::vector<VergeKind> verge_right(nx), verge_left(nx), yard_right(nx), yard_left(nx);
    for (std::size_t i = 0; i < nx; ++i) {
      verge_right[i] = draw_verge(right_);
      verge_left[i] = draw_verge(left_);
      yard_right[i] = draw_verge(right_);
      yard_left[i] = draw_verge(left_);
    }
    // Reflectivities follow the mean KITTI remission of each class (semkitti_00_000000: road 0.21, parking
    // and sidewalk 0.30, terrain 0.31, lane markings 0.41).
    const float road_refl = static_cast<float>(rng_.uniform(0.18, 0.27));
    const float walk_refl = static_cast<float>(rng_.uniform(0.25, 0.35));
    std::vector<GroundCell> cells(nx * ny);
    for (std::size_t i = 0; i < nx; ++i) {
      const double x_lo = i == 0 ? x_min_ - 1000 : xs[i - 1], x_hi = i == xs.size() ? x_max_ + 1000 : xs[i];
      const double xm = i == 0 ? x_hi - 1 : (i == xs.size() ? x_lo + 1 : (x_lo + x_hi) / 2);
      for (std::size_t j = 0; j < ny; ++j) {
        const double y_lo = j == 0 ? -1e6 : ys[j - 1], y_hi = j == ys.size() ? 1e6 : ys[j];
        const double ym = j == 0 ? y_hi - 1 : (j == ys.size() ? y_lo + 1 : (y_lo + y_hi) / 2);
        const int s = ym > 0 ? 1 : -1;
        const SideProfile& sp = side(s);
        const double d = std::abs(ym);
        GroundCell c{0.0, semantic::road, road_refl};
        if (d < sp.road) {
          // driving lanes
        } else if (in_side_street(xm, s)) {
          // the side street's carriageway replaces parking, sidewalk and verge
        } else if (d < sp.curb()) {
          c = {0.0, semantic::parking, static_cast<float>(road_refl * 1.1)};
        } else if (d < sp.sidewalk_end()) {
          c = {sp.curb_height, semantic::sidewalk, walk_refl};
        } else {
          const VergeKind& k = d < sp.verge_end() ? (s > 0 ? verge_left[i] : verge_right[i])
                                                  : (s > 0 ? yard_left[i] : yard_right[i]);
          c = {k.offset, k.semantic, k.refl};
        }
        cells[i * ny + j] = c;
      }
    }
    return cells;
  }

  // Lane markings: dashed lane dividers, a centre line and solid edge lines.
  std::vector<LaneLine> lane_lines() {
    std::vector<LaneLine> lanes;
    lanes.push_back({0.0, 0.075, rng_.chance(0.5) ? 0.0 : 3.0, 6.0});
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      for (int k = 1; k < sp.lanes; ++k) lanes.push_back({s * k * lane_width_, 0.075, 3.0, 6.0});
      lanes.push_back({s * (sp.road - 0.15), 0.075, 0.0, 0.0});
    }
    return lanes;
  }

  void add(SceneObject o, double x, double y, double yaw, bool thing) {
    o.x = x;
    o.y = y;
    o.yaw = yaw;
    if (thing && next_instance_ < 65535) o.instance = static_cast<std::uint16_t>(next_instance_++);
    scene_.objects.push_back(std::move(o));
  }

  // Lowest ground under an upright footprint relative to the ground at its centre (<= 0).
  double sink(double x, double y, double yaw, double half_l, double half_w) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    const double centre = scene_.ground.height_at(x, y);
    double lowest = 0;
    for (double a : {-half_l, half_l})
      for (double b : {-half_w, half_w})
        lowest = std::min(lowest, scene_.ground.height_at(x + c * a - s * b, y + s * a + c * b) - centre);
    return lowest;
  }

  void place_buildings() {
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      double x = x_min_ + rng_.uniform(0.0, 10.0);
      while (x < x_max_) {
        const double len = rng_.uniform(8.0, 35.0);
        const double gap = rng_.chance(0.5) ? rng_.uniform(0.0, 2.0) : rng_.uniform(3.0, 14.0);
        const double cx = x + len / 2;
        if (!in_side_street(x, s, 2.0) && !in_side_street(x + len, s, 2.0) && !in_side_street(cx, s, 2.0) &&
            rng_.chance(p_.building_fill)) {
          const double depth = rng_.uniform(8.0, 20.0);
          const double height = rng_.chance(0.3) ? rng_.uniform(12.0, 25.0) : rng_.uniform(4.0, 12.0);
          const double front = sp.verge_end() + rng_.uniform(0.0, 1.5);
          const double yaw = s > 0 ? 0.0 : kPi;
          SceneObject b = make_building(rng_, len, depth, height);
          const double by = s * (front + depth / 2);
          b.z_offset = sink(cx, by, yaw, len / 2, depth / 2);
          add(std::move(b), cx, by, yaw, false);
        } else if (!in_side_street(cx, s, 1.0) && rng_.chance(0.85)) {
          // An open lot: fenced, walled or hedged along the front.
          const double front = sp.verge_end() + rng_.uniform(0.2, 1.0);
          const double u = rng_.uniform();
          SceneObject f = u < 0.45 ? make_fence(rng_, len) : (u < 0.7 ? make_wall(rng_, len) : make_hedge(rng_, len));
          const double fy = s * front;
          f.z_offset = sink(cx, fy, 0.0, len / 2, 0.3);
          add(std::move(f), cx, fy, 0.0, false);
        }
        x += len + gap;
      }
    }
  }

  void place_street_ends() {
    const double width = left_.verge_end() + right_.verge_end() + 40.0;
    for (int end : {-1, 1}) {
      if (!rng_.chance(p_.street_end_probability)) continue;
      const double dist = rng_.uniform(55.0, std::max(60.0, sensor_.max_range_m * 0.9));
      const double x = end > 0 ? travel_ + dist : -dist;
      const double depth = rng_.uniform(10.0, 20.0), height = rng_.uniform(8.0, 22.0);
      SceneObject b = make_building(rng_, width, depth, height);
      const double bx = x + end * depth / 2;
      const double yaw = end > 0 ? kPi / 2 : -kPi / 2;
      b.z_offset = sink(bx, (left_.verge_end() - right_.verge_end()) / 2, yaw, width / 2, depth / 2) - 0.3;
      add(std::move(b), bx, (left_.verge_end() - right_.verge_end()) / 2, yaw, false);
    }
  }

  void place_street_furniture() {
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      // Poles and street lights at the curb side of the sidewalk, arms over the road.
      for (double x = x_min_ + rng_.uniform(0.0, p_.pole_spacing_m); x < x_max_;
           x += p_.pole_spacing_m * rng_.uniform(0.7, 1.3)) {
        const double y = s * (sp.curb() + rng_.uniform(0.3, 0.6));
        if (in_side_street(x, s, 1.0) || !footprints_.free(x, y, 0.3)) continue;
        footprints_.add(x, y, 0.3);
        add(make_pole(rng_), x, y, s > 0 ? 0.0 : kPi, true);
      }
      for (double x = x_min_ + rng_.uniform(0.0, p_.sign_spacing_m); x < x_max_;
           x += p_.sign_spacing_m * rng_.uniform(0.6, 1.4)) {
        const double y = s * (sp.curb() + rng_.uniform(0.25, 0.5));
        if (in_side_street(x, s, 1.0) || !footprints_.free(x, y, 0.3)) continue;
        footprints_.add(x, y, 0.3);
        add(make_traffic_sign(rng_), x, y, rng_.chance(0.5) ? 0.0 : kPi, true);
      }
    }
  }

  void place_vegetation() {
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      for (double x = x_min_ + rng_.uniform(0.0, p_.tree_spacing_m); x < x_max_;
           x += p_.tree_spacing_m * rng_.uniform(0.6, 1.4)) {
        if (in_side_street(x, s, 3.0) || !rng_.chance(0.8)) continue;
        const double d = sp.verge > 1.5 ? sp.sidewalk_end() + sp.verge * rng_.uniform(0.3, 0.7)
                                        : sp.sidewalk_end() - rng_.uniform(0.6, 1.0);
        const double y = s * d;
        if (!footprints_.free(x, y, 0.6)) continue;
        // Crowns may overhang the sidewalk but not the carriageway, where they would reach into traffic.
        SceneObject tree = make_tree(rng_);
        const double reach = std::max({-tree.lo[0], tree.hi[0], -tree.lo[1], tree.hi[1]}) * std::sqrt(2.0);
        if (d - reach < sp.curb() - 0.3) continue;
        footprints_.add(x, y, 0.6);
        add(std::move(tree), x, y, rng_.uniform(-kPi, kPi), true);
      }
      // Hedges along the back of the sidewalk, in runs broken by gaps and side streets.
      for (double x = x_min_; x < x_max_;) {
        const double run = rng_.uniform(4.0, 25.0);
        const double cx = x + run / 2;
        if (rng_.chance(p_.hedge_share) && !in_side_street(x, s, 1.0) && !in_side_street(x + run, s, 1.0) &&
            !in_side_street(cx, s, 1.0)) {
          SceneObject h = make_hedge(rng_, run);
          const double depth = h.hi[1] - h.lo[1];
          const double hy = s * (sp.sidewalk_end() + depth / 2 + 0.05);
          h.z_offset = sink(cx, hy, 0.0, run / 2, depth / 2);
          add(std::move(h), cx, hy, 0.0, false);
        }
        x += run + rng_.uniform(1.0, 8.0);
      }
      if (sp.verge < 1.0) continue;
      const int bushes = static_cast<int>(p_.bushes_per_100m * (x_max_ - x_min_) / 100.0);
      for (int i = 0; i < bushes; ++i) {
        const double x = rng_.uniform(x_min_, x_max_);
        const double y = s * (sp.sidewalk_end() + rng_.uniform(0.5, sp.verge));
        if (in_side_street(x, s, 2.0) || !footprints_.free(x, y, 0.8)) continue;
        footprints_.add(x, y, 0.8);
        add(make_bush(rng_), x, y, rng_.uniform(-kPi, kPi), false);
      }
    }
  }

  SceneObject make_vehicle(bool allow_bus) {
    if (rng_.chance(p_.heavy_vehicle_share)) return allow_bus && rng_.chance(0.4) ? make_bus(rng_) : make_truck(rng_);
    return make_car(rng_);
  }

  // Would a footprint of radius r, moving from (x, y) at (vx, vy), touch the ego vehicle in any frame?
  bool hits_ego(double x, double y, double vx, double vy, double half_l, double half_w) const {
    for (int f = 0; f < frames_; ++f) {
      const double t = f / sensor_.frame_rate_hz;
      const SensorPose e = scene_.pose_at(t);
      // The ego car is about 4.5 m x 1.8 m around the sensor; keep a metre of clearance.
      const double dx = std::abs(x + vx * t - e.x), dy = std::abs(y + vy * t - e.y);
      if (dx < 2.25 + half_l + 1.0 && dy < 0.9 + half_w + 0.3) return true;
      // Traffic alongside the ego would fill half the frame (10k+ points); keep it a few metres away.
      if (std::hypot(dx, dy) < half_l + 5.0) return true;
    }
    return false;
  }

  // Would it overlap one of the vehicles already in its lane (moving or not) in any frame?
  bool hits_lane_traffic(double x, double y, double vx, double half_l) const {
    for (const auto& m : lane_traffic_)
      if (std::abs(m.y - y) < 1.5)
        for (int f = 0; f < frames_; ++f) {
          const double t = f / sensor_.frame_rate_hz;
          if (std::abs(x + vx * t - (m.x + m.vx * t)) < half_l + m.half_l + 0.8) return true;
        }
    return false;
  }

  void place_parked_vehicles() {
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      if (sp.parking <= 0) continue;
      double x = x_min_ + rng_.uniform(0.0, 5.0);
      while (x < x_max_) {
        SceneObject v = make_vehicle(false);
        const double l = v.hi[0] - v.lo[0], w = v.hi[1] - v.lo[1];
        const double cx = x + l / 2;
        const double gap = rng_.chance(0.25) ? rng_.uniform(0.05, 0.4) : rng_.uniform(0.5, 3.0);
        if (rng_.chance(p_.parked_fill) && !in_side_street(x, s, 1.0) && !in_side_street(x + l, s, 1.0)) {
          const double y = s * (sp.road + std::max(w / 2 + 0.05, sp.parking / 2) + rng_.uniform(-0.1, 0.1));
          const double yaw = (s > 0 ? kPi : 0.0) + (rng_.chance(0.05) ? kPi : 0.0) + rng_.uniform(-0.05, 0.05);
          add(std::move(v), cx, y, yaw, true);
          x += l + gap;
        } else {
          x += l + gap + rng_.uniform(0.0, 4.0);
        }
      }
    }
  }

  void place_moving_vehicles() {
    const double length = x_max_ - x_min_;
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      for (int lane = 0; lane < sp.lanes; ++lane) {
        const int count = static_cast<int>(p_.moving_vehicles_per_100m * length / 100.0 / sp.lanes + rng_.uniform());
        for (int i = 0; i < count; ++i) {
          SceneObject v = make_vehicle(true);
          const double half_l = (v.hi[0] - v.lo[0]) / 2, half_w = (v.hi[1] - v.lo[1]) / 2;
          const bool stopped = rng_.chance(0.15);
          const double speed = stopped ? 0.0 : rng_.uniform(4.0, 14.0);
          const double yaw = (s > 0 ? kPi : 0.0) + rng_.uniform(-0.03, 0.03);
          const double x = rng_.uniform(x_min_, x_max_);
          const double y = s * (lane + 0.5) * lane_width_ + rng_.uniform(-0.25, 0.25);
          const double vx = speed * std::cos(yaw), vy = speed * std::sin(yaw);
          if (hits_ego(x, y, vx, vy, half_l, half_w) || hits_lane_traffic(x, y, vx, half_l)) continue;
          lane_traffic_.push_back({x, y, vx, half_l});
          v.yaw = yaw;
          if (!stopped) set_moving(v, speed);
          add(std::move(v), x, y, yaw, true);
        }
      }
    }
  }

  void place_cyclists() {
    const double length = x_max_ - x_min_;
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      const int count = static_cast<int>(p_.cyclists_per_100m * length / 100.0 + rng_.uniform());
      for (int i = 0; i < count; ++i) {
        SceneObject c = make_cyclist(rng_);
        const double speed = rng_.uniform(2.5, 7.0);
        const double yaw = (s > 0 ? kPi : 0.0) + rng_.uniform(-0.08, 0.08);
        const double x = rng_.uniform(x_min_, x_max_);
        const double y = s * (sp.road - 0.9 + rng_.uniform(-0.2, 0.2));
        const double vx = speed * std::cos(yaw), vy = speed * std::sin(yaw);
        if (hits_ego(x, y, vx, vy, 0.9, 0.35) || hits_lane_traffic(x, y, vx, 0.9)) continue;
        lane_traffic_.push_back({x, y, vx, 0.9});
        c.yaw = yaw;
        set_moving(c, speed);
        add(std::move(c), x, y, yaw, true);
      }
    }
  }

  void place_pedestrians() {
    const double length = x_max_ - x_min_;
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      const int count = static_cast<int>(p_.pedestrians_per_100m * length / 100.0);
      for (int i = 0; i < count; ++i) {
        const double x = rng_.uniform(x_min_, x_max_);
        const double y = s * (sp.curb() + rng_.uniform(0.4, std::max(0.5, sp.sidewalk - 0.4)));
        if (!footprints_.free(x, y, 0.35)) continue;
        const bool walking = rng_.chance(0.5);
        const double heading = walking ? (rng_.chance(0.5) ? 0.0 : kPi) + rng_.uniform(-0.2, 0.2) : rng_.uniform(-kPi, kPi);
        const double speed = walking ? rng_.uniform(0.7, 1.6) : 0.0;
        // Some people stand or walk in groups, shoulder to shoulder.
        const int group = rng_.chance(0.25) ? rng_.between(2, 4) : 1;
        for (int k = 0; k < group; ++k) {
          const double gx = x + (k == 0 ? 0.0 : rng_.uniform(-0.3, 0.3));
          const double gy = y + s * k * rng_.uniform(0.45, 0.65);
          if (k > 0 && std::abs(gy) > sp.sidewalk_end() - 0.2) break;
          SceneObject person = make_pedestrian(rng_);
          const double yaw = heading + (walking ? 0.0 : rng_.uniform(-0.5, 0.5));
          person.yaw = yaw;
          if (walking) set_moving(person, speed);
          footprints_.add(gx, gy, 0.3);
          add(std::move(person), gx, gy, yaw, true);
        }
      }
    }
  }

  void place_bicycle_racks() {
    const double length = x_max_ - x_min_;
    for (int s : {-1, 1}) {
      const SideProfile& sp = side(s);
      const int racks = static_cast<int>(p_.bicycle_racks_per_100m * length / 100.0 + rng_.uniform());
      for (int r = 0; r < racks; ++r) {
        const double x0 = rng_.uniform(x_min_, x_max_);
        const double y = s * (sp.sidewalk_end() - 0.7);
        const int bikes = rng_.between(2, 6);
        const double spacing = rng_.uniform(0.55, 0.8);
        if (in_side_street(x0, s, 2.0) || in_side_street(x0 + bikes * spacing, s, 2.0)) continue;
        if (!footprints_.free(x0 + bikes * spacing / 2, y, bikes * spacing / 2 + 0.3)) continue;
        footprints_.add(x0 + bikes * spacing / 2, y, bikes * spacing / 2 + 0.3);
        for (int b = 0; b < bikes; ++b)
          add(make_bicycle(rng_), x0 + b * spacing, y, (s > 0 ? kPi / 2 : -kPi / 2) + rng_.uniform(-0.1, 0.1), true);
      }
    }
  }

  struct LaneUser {
    double x, y, vx, half_l;
  };

  const SceneParams& p_;
  const data::SensorModel& sensor_;
  int frames_;
  Rng& rng_;
  Scene scene_;
  SideProfile left_, right_;
  std::vector<SideStreet> streets_;
  Footprints footprints_;
  std::vector<LaneUser> lane_traffic_;
  double lane_width_ = 3.3, travel_ = 0, reach_ = 100, x_min_ = -100, x_max_ = 100;
  int next_instance_ = 1;
};

void require(bool ok, const std::string& field, double value, const std::string& rule) {
  if (!ok) throw UsageError("scene." + field + " = " + std::to_string(value) + ": " + rule);
}

}  // namespace

config::Params scene_params_binding(SceneParams& p) {
  config::Params b;
  b.add("ego_speed_min", &p.ego_speed_min, "slowest ego speed, m/s")
      .add("ego_speed_max", &p.ego_speed_max, "fastest ego speed, m/s")
      .add("max_slope", &p.max_slope, "largest ground slope along the street (0.03 = 3 %)")
      .add("max_cross_slope", &p.max_cross_slope, "largest ground slope across the street")
      .add("max_curvature", &p.max_curvature, "largest curvature of the ground along the street, 1/m")
      .add("parked_fill", &p.parked_fill, "share of the parking strips taken by parked vehicles (0-1)")
      .add("moving_vehicles_per_100m", &p.moving_vehicles_per_100m, "moving vehicles per direction per 100 m")
      .add("heavy_vehicle_share", &p.heavy_vehicle_share, "share of trucks and buses among vehicles (0-1)")
      .add("pedestrians_per_100m", &p.pedestrians_per_100m, "pedestrians per sidewalk per 100 m")
      .add("cyclists_per_100m", &p.cyclists_per_100m, "cyclists per direction per 100 m")
      .add("bicycle_racks_per_100m", &p.bicycle_racks_per_100m, "racks of parked bicycles per sidewalk per 100 m")
      .add("tree_spacing_m", &p.tree_spacing_m, "mean spacing of street trees, m")
      .add("pole_spacing_m", &p.pole_spacing_m, "mean spacing of poles and street lights, m")
      .add("sign_spacing_m", &p.sign_spacing_m, "mean spacing of traffic signs, m")
      .add("bushes_per_100m", &p.bushes_per_100m, "shrubs per verge per 100 m")
      .add("building_fill", &p.building_fill, "share of the street front taken by buildings (0-1)")
      .add("hedge_share", &p.hedge_share, "share of the sidewalks' back edge lined with hedges (0-1)")
      .add("side_street_probability", &p.side_street_probability, "chance of side streets (0-1)")
      .add("street_end_probability", &p.street_end_probability, "chance of a building closing each street end (0-1)");
  return b;
}

void validate(const SceneParams& p) {
  require(p.ego_speed_min >= 0, "ego_speed_min", p.ego_speed_min, "must be >= 0");
  require(p.ego_speed_max >= p.ego_speed_min && p.ego_speed_max <= 40, "ego_speed_max", p.ego_speed_max,
          "must be between ego_speed_min and 40 m/s");
  require(p.max_slope >= 0 && p.max_slope <= 0.15, "max_slope", p.max_slope, "must be in [0, 0.15]");
  require(p.max_cross_slope >= 0 && p.max_cross_slope <= 0.1, "max_cross_slope", p.max_cross_slope, "must be in [0, 0.1]");
  require(p.max_curvature >= 0 && p.max_curvature <= 1e-3, "max_curvature", p.max_curvature, "must be in [0, 0.001]");
  for (auto [name, v] : {std::pair{"parked_fill", p.parked_fill}, {"heavy_vehicle_share", p.heavy_vehicle_share},
                         {"building_fill", p.building_fill}, {"hedge_share", p.hedge_share}, {"side_street_probability", p.side_street_probability},
                         {"street_end_probability", p.street_end_probability}})
    require(v >= 0 && v <= 1, name, v, "must be in [0, 1]");
  for (auto [name, v] : {std::pair{"moving_vehicles_per_100m", p.moving_vehicles_per_100m},
                         {"pedestrians_per_100m", p.pedestrians_per_100m}, {"cyclists_per_100m", p.cyclists_per_100m},
                         {"bicycle_racks_per_100m", p.bicycle_racks_per_100m}, {"bushes_per_100m", p.bushes_per_100m}})
    require(v >= 0 && v <= 200, name, v, "must be in [0, 200]");
  for (auto [name, v] : {std::pair{"tree_spacing_m", p.tree_spacing_m}, {"pole_spacing_m", p.pole_spacing_m},
                         {"sign_spacing_m", p.sign_spacing_m}})
    require(v >= 1 && v <= 10000, name, v, "must be in [1, 10000] m");
}

Scene generate_scene(const SceneParams& params, const data::SensorModel& sensor, int frames, Rng& rng) {
  validate(params);
  if (frames < 1) throw UsageError("a sequence needs at least 1 frame, got " + std::to_string(frames));
  return Builder(params, sensor, frames, rng).build();
}

}  // namespace psa::synth
