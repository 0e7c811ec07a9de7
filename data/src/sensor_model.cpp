#include "psa/data/sensor_model.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>

#include "psa/common/error.hpp"

namespace psa::embedded {
extern const std::string_view sensors_yaml;
}

namespace psa::data {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string fmt(double v) {
  std::string s = std::to_string(v);
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

class SensorReader {
 public:
  SensorReader(const YAML::Node& node, std::string source, std::string sensor)
      : node_(node), source_(std::move(source)), sensor_(std::move(sensor)) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw Error("sensor '" + sensor_ + "': " + what, {source_, ""});
  }

  template <class T>
  T required(const char* key) const {
    if (!node_[key]) fail(std::string("missing key '") + key + "'");
    return convert<T>(node_[key], key);
  }
  template <class T>
  T optional(const char* key, T fallback) const {
    if (!node_[key]) return fallback;
    return convert<T>(node_[key], key);
  }
  const YAML::Node& node() const { return node_; }

  template <class T>
  T convert(const YAML::Node& n, const std::string& key) const {
    try {
      return n.as<T>();
    } catch (const YAML::Exception&) {
      fail("key '" + key + "' has an invalid value");
    }
  }

 private:
  YAML::Node node_;
  std::string source_, sensor_;
};

void check_positive(const SensorReader& r, double v, const char* what) {
  if (!(v > 0) || !std::isfinite(v)) r.fail(std::string(what) + " must be positive, got " + fmt(v));
}

// The scalar fields' ranges.
void check_scalars(const SensorReader& r, const SensorModel& s) {
  if (s.channels < 1 || s.channels > 1024) r.fail("channels must be in [1, 1024], got " + std::to_string(s.channels));
  if (s.columns < 1 || s.columns > 65536) r.fail("columns must be in [1, 65536], got " + std::to_string(s.columns));
  if (!(s.fov_up_deg > s.fov_down_deg) || s.fov_up_deg > 90 || s.fov_down_deg < -90)
    r.fail("field of view up " + fmt(s.fov_up_deg) + " deg / down " + fmt(s.fov_down_deg) +
           " deg: need -90 <= down < up <= 90");
  check_positive(r, s.min_range_m, "min_range_m");
  check_positive(r, s.max_range_m, "max_range_m");
  if (s.max_range_m <= s.min_range_m)
    r.fail("max_range_m " + fmt(s.max_range_m) + " must exceed min_range_m " + fmt(s.min_range_m));
  check_positive(r, s.height_m, "height_m");
  check_positive(r, s.frame_rate_hz, "frame_rate_hz");
  check_positive(r, s.detection_range_m, "detection_range_m");
  if (!(s.range_noise_m >= 0) || s.range_noise_m > 1) r.fail("range_noise_m must be in [0, 1], got " + fmt(s.range_noise_m));
  if (!(s.dropout >= 0 && s.dropout < 1)) r.fail("dropout must be in [0, 1), got " + fmt(s.dropout));
}

// elevations_deg: a strictly decreasing table of `channels` beams within a few degrees of the field of view, or
// evenly spaced over it when absent.
void read_elevations(const SensorReader& r, const YAML::Node& node, SensorModel& s) {
  if (node["elevations_deg"]) {
    s.elevations_deg = r.convert<std::vector<double>>(node["elevations_deg"], "elevations_deg");
    if (static_cast<int>(s.elevations_deg.size()) != s.channels)
      r.fail("elevations_deg has " + std::to_string(s.elevations_deg.size()) + " entries, channels is " +
             std::to_string(s.channels));
    for (std::size_t i = 1; i < s.elevations_deg.size(); ++i)
      if (!(s.elevations_deg[i] < s.elevations_deg[i - 1]))
        r.fail("elevations_deg must decrease strictly (ring 0 is the highest beam); entry " + std::to_string(i) +
               " = " + fmt(s.elevations_deg[i]) + " follows " + fmt(s.elevations_deg[i - 1]));
    // A measured table may stray from the nominal field of view, but not by more than a few degrees.
    const double slack = 3.0;
    if (s.elevations_deg.front() > s.fov_up_deg + slack || s.elevations_deg.back() < s.fov_down_deg - slack)
      r.fail("elevations_deg spans " + fmt(s.elevations_deg.front()) + " to " + fmt(s.elevations_deg.back()) +
             " deg, far outside the field of view " + fmt(s.fov_up_deg) + " to " + fmt(s.fov_down_deg));
  } else {
    s.elevations_deg.resize(static_cast<std::size_t>(s.channels));
    const double step = s.channels > 1 ? (s.fov_up_deg - s.fov_down_deg) / (s.channels - 1) : 0.0;
    for (int i = 0; i < s.channels; ++i) s.elevations_deg[static_cast<std::size_t>(i)] = s.fov_up_deg - i * step;
  }
}

void read_intensity(const SensorReader& r, const YAML::Node& node, SensorModel& s) {
  if (const YAML::Node in = node["intensity"]) {
    if (!in.IsMap()) r.fail("intensity must be a mapping {scale, incidence_exponent, noise}");
    for (const auto& kv : in) {
      const std::string key = kv.first.as<std::string>();
      const double v = r.convert<double>(kv.second, "intensity." + key);
      if (key == "scale") s.intensity.scale = v;
      else if (key == "incidence_exponent") s.intensity.incidence_exponent = v;
      else if (key == "noise") s.intensity.noise = v;
      else r.fail("unknown key 'intensity." + key + "' (valid: scale, incidence_exponent, noise)");
    }
    check_positive(r, s.intensity.scale, "intensity.scale");
    if (!(s.intensity.noise >= 0)) r.fail("intensity.noise must be >= 0");
    if (!(s.intensity.incidence_exponent >= 0)) r.fail("intensity.incidence_exponent must be >= 0");
  }
}

void read_self_occlusion(const SensorReader& r, const YAML::Node& node, SensorModel& s) {
  if (const YAML::Node occ = node["self_occlusion"]) {
    if (!occ.IsSequence()) r.fail("self_occlusion must be a list");
    for (const auto& o : occ) {
      const auto az = r.convert<std::vector<double>>(o["azimuth_deg"], "self_occlusion.azimuth_deg");
      if (az.size() != 2) r.fail("self_occlusion.azimuth_deg needs [from, to], got " + std::to_string(az.size()) + " values");
      SelfOcclusion so;
      so.azimuth_from_deg = az[0];
      so.azimuth_to_deg = az[1];
      so.below_deg = r.convert<double>(o["below_deg"], "self_occlusion.below_deg");
      if (o["above_deg"]) so.above_deg = r.convert<double>(o["above_deg"], "self_occlusion.above_deg");
      if (!(so.above_deg < so.below_deg))
        r.fail("self_occlusion above_deg " + fmt(so.above_deg) + " must be below below_deg " + fmt(so.below_deg));
      for (double a : az)
        if (!(a > -180.0 - 1e-9 && a <= 180.0)) r.fail("self_occlusion azimuth " + fmt(a) + " is outside (-180, 180]");
      s.self_occlusion.push_back(so);
    }
  }
}

void check_known_keys(const SensorReader& r, const YAML::Node& node) {
  static const char* const known[] = {"name", "short", "aliases", "description", "channels", "fov_up_deg",
                                      "fov_down_deg", "elevations_deg", "columns", "min_range_m", "max_range_m",
                                      "height_m", "frame_rate_hz", "range_noise_m", "dropout", "detection_range_m",
                                      "intensity", "self_occlusion"};
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (std::find_if(std::begin(known), std::end(known), [&](const char* k) { return key == k; }) == std::end(known))
      r.fail("unknown key '" + key + "'");
  }
}

SensorModel read_sensor(const YAML::Node& node, const std::string& source, std::size_t index) {
  // Subscripting a scalar node throws, so the mapping check comes before the name lookup.
  const bool named = node.IsMap() && node["name"] && node["name"].IsScalar();
  const std::string label = named ? node["name"].as<std::string>() : "#" + std::to_string(index);
  SensorReader r(node, source, label);
  if (!node.IsMap()) r.fail("entry is not a mapping");
  SensorModel s;
  s.name = r.required<std::string>("name");
  s.short_name = r.required<std::string>("short");
  s.aliases = r.optional<std::vector<std::string>>("aliases", {});
  s.description = r.optional<std::string>("description", "");
  s.channels = r.required<int>("channels");
  s.fov_up_deg = r.required<double>("fov_up_deg");
  s.fov_down_deg = r.required<double>("fov_down_deg");
  s.columns = r.required<int>("columns");
  s.min_range_m = r.required<double>("min_range_m");
  s.max_range_m = r.required<double>("max_range_m");
  s.height_m = r.required<double>("height_m");
  s.frame_rate_hz = r.optional<double>("frame_rate_hz", 10.0);
  s.range_noise_m = r.optional<double>("range_noise_m", 0.0);
  s.dropout = r.optional<double>("dropout", 0.0);
  s.detection_range_m = r.optional<double>("detection_range_m", 50.0);

  check_scalars(r, s);
  read_elevations(r, node, s);
  read_intensity(r, node, s);
  read_self_occlusion(r, node, s);
  check_known_keys(r, node);
  return s;
}

}  // namespace

double SensorModel::elevation_rad(int ring) const {
  return elevations_deg.at(static_cast<std::size_t>(ring)) * kDegToRad;
}

double SensorModel::azimuth_rad(int column) const {
  double a = 2.0 * std::numbers::pi * (column + 0.5) / columns;
  if (a >= std::numbers::pi) a -= 2.0 * std::numbers::pi;
  return a;
}

int SensorModel::column_of(double azimuth) const {
  constexpr double two_pi = 2.0 * std::numbers::pi;
  double a = std::fmod(azimuth, two_pi);
  if (a < 0) a += two_pi;
  int c = static_cast<int>(a / two_pi * columns);
  return std::clamp(c, 0, columns - 1);
}

int SensorModel::ring_of(double elevation) const {
  const double e = elevation / kDegToRad;
  const auto& el = elevations_deg;
  const std::size_t n = el.size();
  if (n == 0) return -1;
  if (n == 1) return std::abs(e - el[0]) <= 0.5 ? 0 : -1;
  const double top_half = (el[0] - el[1]) / 2, bottom_half = (el[n - 2] - el[n - 1]) / 2;
  if (e > el[0] + top_half || e < el[n - 1] - bottom_half) return -1;
  // Elevations decrease: find the first ring at or below e, then pick the nearer of it and its upper neighbour.
  const auto it = std::lower_bound(el.begin(), el.end(), e, [](double a, double b) { return a > b; });
  if (it == el.begin()) return 0;
  if (it == el.end()) return static_cast<int>(n - 1);
  const auto i = static_cast<std::size_t>(it - el.begin());
  return (el[i - 1] - e) < (e - el[i]) ? static_cast<int>(i - 1) : static_cast<int>(i);
}

bool SensorModel::self_occluded(int ring, double azimuth) const {
  if (self_occlusion.empty()) return false;
  const double elev = elevations_deg.at(static_cast<std::size_t>(ring));
  const double az = azimuth / kDegToRad;
  for (const auto& o : self_occlusion) {
    if (elev >= o.below_deg || elev <= o.above_deg) continue;
    const bool inside = o.azimuth_from_deg <= o.azimuth_to_deg
                            ? (az >= o.azimuth_from_deg && az <= o.azimuth_to_deg)
                            : (az >= o.azimuth_from_deg || az <= o.azimuth_to_deg);
    if (inside) return true;
  }
  return false;
}

std::vector<SensorModel> parse_sensor_table(std::string_view yaml, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw Error("invalid YAML at line " + std::to_string(e.mark.line + 1) + ": " + e.msg, {source, ""});
  }
  if (!root.IsMap() || !root["sensors"] || !root["sensors"].IsSequence())
    throw Error("a sensor table needs a top-level 'sensors:' list", {source, ""});
  std::vector<SensorModel> out;
  std::size_t index = 0;
  for (const auto& node : root["sensors"]) {
    // yaml-cpp throws its own exceptions for structure the field checks do not anticipate (a list where a
    // mapping belongs, a non-scalar key, ...): report them as bad input of this sensor, never as a crash.
    try {
      out.push_back(read_sensor(node, source, index));
    } catch (const YAML::Exception& e) {
      throw Error("sensor #" + std::to_string(index) + ": malformed entry at line " + std::to_string(e.mark.line + 1) +
                      ": " + e.msg,
                  {source, ""});
    }
    ++index;
  }
  // Names must be unambiguous across short names, long names and aliases.
  std::vector<std::pair<std::string, std::string>> seen;
  for (const auto& s : out) {
    std::vector<std::string> names = {s.short_name, s.name};
    names.insert(names.end(), s.aliases.begin(), s.aliases.end());
    for (const auto& n : names) {
      const std::string key = lower(n);
      for (const auto& [other_key, owner] : seen)
        if (other_key == key)
          throw Error("sensor name '" + n + "' is used by both '" + owner + "' and '" + s.name + "'", {source, ""});
      seen.emplace_back(key, s.name);
    }
  }
  if (out.empty()) throw Error("the sensor table lists no sensors", {source, ""});
  return out;
}

const std::vector<SensorModel>& sensor_table() {
  static const std::vector<SensorModel> table = parse_sensor_table(embedded::sensors_yaml, "data/sensors/sensors.yaml");
  return table;
}

const SensorModel& sensor_by_name(std::string_view name) {
  const std::string key = lower(name);
  for (const auto& s : sensor_table()) {
    if (lower(s.short_name) == key || lower(s.name) == key) return s;
    for (const auto& a : s.aliases)
      if (lower(a) == key) return s;
  }
  throw UsageError("unknown sensor '" + std::string(name) + "'; known sensors: " + known_sensor_names());
}

std::string known_sensor_names() {
  std::string out;
  for (const auto& s : sensor_table()) out += (out.empty() ? "" : ", ") + s.short_name + " (" + s.name + ")";
  return out;
}

}  // namespace psa::data
