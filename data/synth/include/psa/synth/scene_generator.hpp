#pragma once
// Procedural street scenes: a straight street along world +x with lanes, lane markings, optional parking
// strips, curbs, raised sidewalks, verges of terrain or other ground and side streets, on gently sloped and
// curved ground; buildings, walls, fences and hedges along it; trees, poles, street lights and traffic signs;
// parked and moving cars, trucks and buses, pedestrians (some in touching groups), cyclists and racks of
// parked bicycles. The ego vehicle drives down a right-hand lane for the length of a sequence.
#include "psa/common/config.hpp"
#include "psa/data/sensor_model.hpp"
#include "psa/synth/random.hpp"
#include "psa/synth/scene.hpp"

namespace psa::synth {

struct SceneParams {
  double ego_speed_min = 2.0;             // ego speed range, m/s (KITTI's urban drives: 0-12 m/s)
  double ego_speed_max = 11.0;            // m/s
  double max_slope = 0.03;                // largest ground slope along the street (3 %)
  double max_cross_slope = 0.01;          // largest slope across the street
  double max_curvature = 8e-5;            // largest curvature of the base surface along the street, 1/m
  double parked_fill = 0.4;               // share of parking-strip length taken by parked vehicles
  double moving_vehicles_per_100m = 1.5;  // moving vehicles per lane direction per 100 m of street
  double heavy_vehicle_share = 0.15;      // share of trucks and buses among vehicles
  double pedestrians_per_100m = 4.0;      // per sidewalk
  double cyclists_per_100m = 1.0;         // per driving direction
  double bicycle_racks_per_100m = 0.6;    // per sidewalk
  double tree_spacing_m = 8.0;            // mean distance between street trees along each side
  double pole_spacing_m = 28.0;           // mean distance between poles / street lights along each side
  double sign_spacing_m = 40.0;           // mean distance between traffic signs along each side
  double bushes_per_100m = 12.0;          // shrubs on the verges, per side
  double building_fill = 0.85;            // share of the street front taken by buildings
  double hedge_share = 0.4;               // share of the sidewalks' back edge lined with hedges
  double side_street_probability = 0.6;   // chance of a side street crossing the visible part of the street
  double street_end_probability = 0.5;    // chance, at each end, of a building closing the street
};

// Binds SceneParams fields to config keys (no prefix; the tool applies them under "scene.").
config::Params scene_params_binding(SceneParams& p);
// Throws psa::UsageError naming the field when a value is out of range.
void validate(const SceneParams& p);

// Builds the scene for a sequence of `frames` frames of `sensor`, all randomness from `rng`.
Scene generate_scene(const SceneParams& params, const data::SensorModel& sensor, int frames, Rng& rng);

}  // namespace psa::synth
