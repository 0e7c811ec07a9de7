#pragma once
// The random beam-pattern augmentation: draws a target sensor and a mounting height, then re-renders the scene
// ("single"), or renders it into every sensor and pastes azimuth sectors of the other sensors' renderings over
// the drawn one ("mixed", the paper's PolarMix variant).
#include <string>
#include <vector>

#include "psa/augment/beam_render.hpp"
#include "psa/augment/random.hpp"
#include "psa/augment/scene.hpp"
#include "psa/common/config.hpp"

namespace psa::augment {

struct BeamAugmentParams {
  std::string sensors = "v32,v64,o64";     // target sensors, comma separated or a YAML list, any sensor-table name
  std::vector<double> probabilities{0.6, 0.2, 0.2};       // draw weight per sensor (the paper's final configs)
  std::string mode = "single";            // single | mixed (the ablation prefers single)
  double mount_height_m = 1.73;           // base virtual mounting height above the ground, metres (reference)
  double height_jitter_low_m = -0.25;     // height += U(low, high), metres (reference: random_lidar_height)
  double height_jitter_high_m = 0.02;     // upper end of the jitter, metres
  bool random_height = true;              // draw the jitter; false = exactly mount_height_m
  double source_height_m = 1.73;          // height of the sensor that recorded the scene (KITTI: 1.73 m)
  std::string sampling = "centre";        // centre | corner (the reference's pixel-corner quirk)
  std::string box_centres = "snap";       // snap (reference) | follow_points | keep; see BoxCentreMode
  int mixed_sectors = 5;                  // mixed mode: sectors replaced (reference: 5)
  double mixed_sector_min_deg = 10;       // mixed mode: sector width range, degrees (reference: 10-90)
  double mixed_sector_max_deg = 90;

  // Binds every field to config keys.
  config::Params bind();
  // `sensors` split into names ("[v32, v64]" and "v32,v64" both work).
  std::vector<std::string> sensor_names() const;
  // Throws psa::UsageError: unknown sensor, weights not matching sensors or all zero, bad mode, ...
  void validate() const;
};

struct BeamAugmentResult {
  Scene scene;                 // the re-rendered scene
  std::string sensor;          // the sensor drawn (in mixed mode: the base rendering)
  double height_m = 0;         // the virtual mounting height used, metres
};

BeamAugmentResult apply_beam_augmentation(const Scene& scene, const BeamAugmentParams& params, Rng& rng);

}  // namespace psa::augment
