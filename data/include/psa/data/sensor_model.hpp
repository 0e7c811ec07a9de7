#pragma once
// LiDAR sensor models (beam elevations, horizontal resolution, range limits, mounting height, noise and
// intensity behaviour), read from the YAML table data/sensors/sensors.yaml that is compiled into psa_data.
// Used by psa-synth to render scenes and by the beam-pattern augmentation to re-render clouds, so this header
// depends on nothing but the standard library (the YAML parsing stays inside psa_data).
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace psa::data {

// A sector the ego vehicle hides from low beams (roof rack, mirrors, bonnet).
struct SelfOcclusion {
  double azimuth_from_deg = 0;  // sector start, degrees counter-clockwise from +x, in (-180, 180]
  double azimuth_to_deg = 0;    // sector end; smaller than the start when the sector wraps through 180
  double below_deg = -90;       // beams with an elevation below this (degrees) get no return in the sector ...
  double above_deg = -90;       // ... and above this one (lower beams look past the obstruction)
};

// How the intensity of a return is formed from the surface reflectivity (0-1).
struct IntensityModel {
  double scale = 1.0;               // full-scale value: 1 for KITTI-style remission, 255 for Ouster/nuScenes
  double incidence_exponent = 0.1;  // return strength ~ reflectivity * cos(incidence)^exponent
  double noise = 0.04;              // standard deviation of the additive noise, as a fraction of full scale
};

struct SensorModel {
  std::string name;                     // long name, e.g. "velodyne-hdl64e"
  std::string short_name;               // short name, e.g. "v64" (the paper's naming)
  std::vector<std::string> aliases;     // further accepted names
  std::string description;              // one line for listings
  int channels = 0;                     // number of beams H (rings)
  double fov_up_deg = 0;                // nominal upper edge of the vertical field of view, degrees
  double fov_down_deg = 0;              // nominal lower edge (negative), degrees
  std::vector<double> elevations_deg;   // elevation of each ring, ring 0 highest, strictly decreasing
  int columns = 0;                      // horizontal resolution W: firings per revolution
  double min_range_m = 0;               // closer returns are discarded, metres
  double max_range_m = 0;               // farther returns are discarded, metres
  double height_m = 0;                  // mounting height above the ground, metres
  double frame_rate_hz = 10;            // revolutions per second (frame spacing of a sequence)
  double range_noise_m = 0;             // standard deviation of the range error, clipped at 3 sigma, metres
  double dropout = 0;                   // fraction of returns lost at random
  double detection_range_m = 50;        // range at which a 10 % reflective target at normal incidence is detected
  IntensityModel intensity;             // reflectivity -> intensity
  std::vector<SelfOcclusion> self_occlusion;  // sectors hidden by the ego vehicle

  // Elevation of ring r in radians; r must be in [0, channels).
  double elevation_rad(int ring) const;
  // Azimuth of column c in radians, in [-pi, pi): 2*pi*(c + 0.5)/W wrapped, i.e. counter-clockwise from +x.
  double azimuth_rad(int column) const;
  // Column whose azimuth interval [2*pi*c/W, 2*pi*(c+1)/W) contains `azimuth_rad` (any value; wrapped).
  int column_of(double azimuth_rad) const;
  // Ring whose elevation is nearest to `elevation_rad`, or -1 if it is more than half a beam spacing
  // outside the first or last beam.
  int ring_of(double elevation_rad) const;
  // True if the ego vehicle blocks the beam of `ring` at `azimuth_rad`.
  bool self_occluded(int ring, double azimuth_rad) const;
  // Number of rays per revolution (channels * columns).
  std::size_t rays() const { return static_cast<std::size_t>(channels) * static_cast<std::size_t>(columns); }
};

// Parses a sensor table ("sensors:" list). Throws psa::Error naming `source` and the sensor on any invalid
// field (missing keys, elevations not matching channels or not decreasing, non-positive ranges, ...).
std::vector<SensorModel> parse_sensor_table(std::string_view yaml, const std::string& source);

// The table shipped with the project (data/sensors/sensors.yaml), parsed once.
const std::vector<SensorModel>& sensor_table();

// Looks a sensor up by short name, long name or alias (case-insensitive). Unknown names throw
// psa::UsageError listing the known sensors.
const SensorModel& sensor_by_name(std::string_view name);

// "v64 (velodyne-hdl64e), v32 (velodyne-hdl32e), ..." for help texts and error messages.
std::string known_sensor_names();

}  // namespace psa::data
