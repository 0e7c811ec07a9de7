#include "psa/augment/beam_augment.hpp"

#include <cmath>
#include <numbers>
#include <sstream>

namespace psa::augment {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

double azimuth_0_2pi(double x, double y) {
  const double a = std::atan2(y, x);
  return a < 0 ? a + kTwoPi : a;
}

struct Sector {
  double start = 0, width = 0;  // radians; start in [0, 2pi)
  bool contains(double azimuth) const {
    double rel = azimuth - start;
    if (rel < 0) rel += kTwoPi;
    return rel < width;
  }
};

PixelSampling parse_sampling(const std::string& s) {
  return s == "corner" ? PixelSampling::corner : PixelSampling::centre;
}

}  // namespace

config::Params BeamAugmentParams::bind() {
  config::Params p;
  p.add("sensors", &sensors, "target sensors, comma separated or a YAML list (any name of the sensor table)");
  p.add("probabilities", &probabilities, "draw weight per sensor (paper: 0.6, 0.2, 0.2)");
  p.add_choice("mode", &mode, {"single", "mixed"}, "single: one sensor; mixed: sectors of the others pasted in");
  p.add("mount_height_m", &mount_height_m, "base virtual mounting height above the ground, metres");
  p.add("height_jitter_low_m", &height_jitter_low_m, "lower end of the height jitter, metres");
  p.add("height_jitter_high_m", &height_jitter_high_m, "upper end of the height jitter, metres");
  p.add("random_height", &random_height, "draw the height jitter");
  p.add("source_height_m", &source_height_m, "mounting height of the recording sensor, metres");
  p.add_choice("sampling", &sampling, {"centre", "corner"}, "back-projection at pixel centres or corners");
  p.add_choice("box_centres", &box_centres, {"snap", "follow_points", "keep"},
               "box centres: snapped like points, moved with their points, or kept");
  p.add("mixed_sectors", &mixed_sectors, "mixed mode: number of sectors replaced");
  p.add("mixed_sector_min_deg", &mixed_sector_min_deg, "mixed mode: smallest sector width, degrees");
  p.add("mixed_sector_max_deg", &mixed_sector_max_deg, "mixed mode: largest sector width, degrees");
  return p;
}

std::vector<std::string> BeamAugmentParams::sensor_names() const {
  std::string text = sensors;
  for (char& ch : text)
    if (ch == '[' || ch == ']' || ch == ',') ch = ' ';
  std::istringstream in(text);
  std::vector<std::string> names;
  for (std::string name; in >> name;) names.push_back(name);
  return names;
}

void BeamAugmentParams::validate() const {
  const auto names = sensor_names();
  if (names.empty()) throw UsageError("beam augmentation: no target sensors given");
  for (const auto& name : names) data::sensor_by_name(name);  // throws UsageError listing the known ones
  if (probabilities.size() != names.size())
    throw UsageError("beam augmentation: " + std::to_string(probabilities.size()) + " probabilities for " +
                     std::to_string(names.size()) + " sensors");
  double total = 0;
  for (const double p : probabilities) {
    if (!(p >= 0) || !std::isfinite(p)) throw UsageError("beam augmentation: probability " + std::to_string(p) +
                                                         " is not a finite non-negative number");
    total += p;
  }
  if (!(total > 0)) throw UsageError("beam augmentation: the probabilities sum to 0");
  if (mode != "single" && mode != "mixed") throw UsageError("beam augmentation: mode '" + mode + "' is not single|mixed");
  if (sampling != "centre" && sampling != "corner")
    throw UsageError("beam augmentation: sampling '" + sampling + "' is not centre|corner");
  if (box_centres != "snap" && box_centres != "follow_points" && box_centres != "keep")
    throw UsageError("beam augmentation: box_centres '" + box_centres + "' is not snap|follow_points|keep");
  if (!std::isfinite(mount_height_m) || !std::isfinite(source_height_m) || !std::isfinite(height_jitter_low_m) ||
      !std::isfinite(height_jitter_high_m) || height_jitter_low_m > height_jitter_high_m)
    throw UsageError("beam augmentation: height jitter [" + std::to_string(height_jitter_low_m) + ", " +
                     std::to_string(height_jitter_high_m) + "] or heights are invalid");
  if (mixed_sectors < 0 || !(mixed_sector_min_deg > 0) || mixed_sector_max_deg < mixed_sector_min_deg ||
      mixed_sector_max_deg > 360)
    throw UsageError("beam augmentation: mixed sectors " + std::to_string(mixed_sectors) + " of " +
                     std::to_string(mixed_sector_min_deg) + " .. " + std::to_string(mixed_sector_max_deg) +
                     " degrees are invalid");
}

BeamAugmentResult apply_beam_augmentation(const Scene& scene, const BeamAugmentParams& params, Rng& rng) {
  params.validate();
  check_scene(scene, "beam augmentation");
  const auto names = params.sensor_names();
  const std::size_t base = rng.weighted(params.probabilities.data(), params.probabilities.size());
  const double height = params.mount_height_m + (params.random_height ? rng.uniform(params.height_jitter_low_m,
                                                                                    params.height_jitter_high_m)
                                                                      : 0.0);
  RenderParams render;
  render.height_offset_m = height - params.source_height_m;
  render.sampling = parse_sampling(params.sampling);
  render.box_centres = params.box_centres == "follow_points" ? BoxCentreMode::follow_points
                       : params.box_centres == "keep"        ? BoxCentreMode::keep
                                                             : BoxCentreMode::snap;

  BeamAugmentResult result;
  result.sensor = data::sensor_by_name(names[base]).short_name;
  result.height_m = height;
  if (params.mode == "single") {
    result.scene = to_scene(scene, render_beam_pattern(scene, data::sensor_by_name(names[base]), render));
    return result;
  }

  // Mixed: every sensor renders the same scene at the same height; sector i then shows the i-th of the other
  // sensors, cyclically (the reference takes sensor i mod 3, which can be the base itself).
  std::vector<Scene> renderings;
  for (const auto& name : names) renderings.push_back(to_scene(scene, render_beam_pattern(scene, data::sensor_by_name(name), render)));
  std::vector<Sector> sectors(static_cast<std::size_t>(params.mixed_sectors));
  for (auto& s : sectors) {
    s.start = rng.uniform(0, kTwoPi);
    s.width = rng.uniform(params.mixed_sector_min_deg, params.mixed_sector_max_deg) * std::numbers::pi / 180.0;
  }
  const auto owner = [&](double azimuth) {
    std::size_t who = base;
    for (std::size_t i = 0; i < sectors.size(); ++i)
      if (sectors[i].contains(azimuth))
        who = names.size() > 1 ? (base + 1 + i % (names.size() - 1)) % names.size() : base;
    return who;
  };
  Scene& out = result.scene;
  out.context = scene.context;
  out.boxes = renderings[base].boxes;
  for (std::size_t k = 0; k < renderings.size(); ++k) {
    const Scene& r = renderings[k];
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (owner(azimuth_0_2pi(r.cloud.x[i], r.cloud.y[i])) != k) continue;
      out.cloud.x.push_back(r.cloud.x[i]);
      out.cloud.y.push_back(r.cloud.y[i]);
      out.cloud.z.push_back(r.cloud.z[i]);
      out.cloud.intensity.push_back(r.cloud.intensity[i]);
      out.cloud.ring.push_back(r.cloud.ring[i]);
      out.cluster.push_back(r.cluster[i]);
    }
  }
  for (std::size_t b = 0; b < out.boxes.size(); ++b) {
    const auto& snapped = renderings[base].boxes[b].box;
    out.boxes[b].box = renderings[owner(azimuth_0_2pi(snapped.cx, snapped.cy))].boxes[b].box;
  }
  return result;
}

}  // namespace psa::augment
