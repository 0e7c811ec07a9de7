#include "psa/data/learning_map.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <utility>

#include "psa/common/error.hpp"

namespace psa::embedded {
extern const std::string_view semantickitti_map_yaml;
extern const std::string_view nuscenes_map_yaml;
extern const std::string_view waymo_map_yaml;
}  // namespace psa::embedded

namespace psa::data {
namespace {

constexpr std::uint32_t kMaxRaw = 0xFFFF;

[[noreturn]] void fail(const std::string& source, const std::string& message) { throw Error(message, {source, ""}); }

YAML::Node required(const YAML::Node& root, const char* key, const std::string& source) {
  const YAML::Node n = root[key];
  if (!n) fail(source, std::string("learning map lacks '") + key + "'");
  return n;
}

template <class T>
T scalar(const YAML::Node& n, const std::string& what, const std::string& source) {
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    fail(source, what + " is not a valid value: '" + (n.IsScalar() ? n.Scalar() : std::string("<not a scalar>")) + "'");
  }
}

std::uint32_t raw_id(const YAML::Node& n, const std::string& source) {
  const auto v = scalar<std::int64_t>(n, "raw id", source);
  if (v < 0 || v > static_cast<std::int64_t>(kMaxRaw))
    fail(source, "raw id " + std::to_string(v) + " is outside 0..65535");
  return static_cast<std::uint32_t>(v);
}

struct BuiltIn {
  std::string_view name;
  const std::string_view* yaml;
  const char* file;
};

const std::array<BuiltIn, 3> kBuiltIns = {{
    {"semantickitti", &psa::embedded::semantickitti_map_yaml, "data/maps/semantickitti.yaml"},
    {"nuscenes", &psa::embedded::nuscenes_map_yaml, "data/maps/nuscenes.yaml"},
    {"waymo", &psa::embedded::waymo_map_yaml, "data/maps/waymo.yaml"},
}};

}  // namespace

LearningMap LearningMap::from_yaml(std::string_view yaml, const std::string& source) {
  // yaml-cpp throws its own exceptions for odd shapes (a mapping used as a key, say); they become psa::Error.
  try {
    const YAML::Node root = YAML::Load(std::string(yaml));
    if (!root.IsMap()) fail(source, "a learning map must be a YAML mapping");

    LearningMap m;
    m.dataset_ = scalar<std::string>(required(root, "dataset", source), "dataset", source);
    const YAML::Node classes = required(root, "classes", source);
    if (!classes.IsSequence() || classes.size() == 0) fail(source, "'classes' must be a non-empty list of names");
    for (const YAML::Node& c : classes) m.class_names_.push_back(scalar<std::string>(c, "class name", source));
    if (m.class_names_.size() > kMaxRaw) fail(source, "too many classes");

    const auto num = static_cast<std::int64_t>(m.class_names_.size());
    const auto ignore = scalar<std::int64_t>(required(root, "ignore_id", source), "ignore_id", source);
    if (ignore < 0 || ignore >= num)
      fail(source,
           "ignore_id " + std::to_string(ignore) + " is not a training id (0.." + std::to_string(num - 1) + ")");
    m.ignore_id_ = static_cast<std::uint16_t>(ignore);

    const YAML::Node table = required(root, "learning_map", source);
    if (!table.IsMap() || table.size() == 0) fail(source, "'learning_map' must be a non-empty mapping raw -> train");
    std::vector<std::pair<std::uint32_t, std::int64_t>> entries;
    for (const auto& kv : table) {
      const std::uint32_t raw = raw_id(kv.first, source);
      const auto train = scalar<std::int64_t>(kv.second, "training id of raw " + std::to_string(raw), source);
      if (train < 0 || train >= num)
        fail(source, "raw id " + std::to_string(raw) + " maps to " + std::to_string(train) +
                         ", which is not a training id (0.." + std::to_string(num - 1) + ")");
      entries.emplace_back(raw, train);
    }
    std::uint32_t max_raw = 0;
    for (const auto& [raw, train] : entries) max_raw = std::max(max_raw, raw);
    m.train_of_raw_.assign(max_raw + 1, -1);
    for (const auto& [raw, train] : entries) {
      if (m.train_of_raw_[raw] >= 0) fail(source, "raw id " + std::to_string(raw) + " appears twice in learning_map");
      m.train_of_raw_[raw] = static_cast<std::int32_t>(train);
    }

    m.raw_names_.assign(max_raw + 1, "");
    if (const YAML::Node names = root["raw_names"]) {
      if (!names.IsMap()) fail(source, "'raw_names' must be a mapping raw -> name");
      for (const auto& kv : names) {
        const std::uint32_t raw = raw_id(kv.first, source);
        if (!m.knows(raw)) fail(source, "raw_names names raw id " + std::to_string(raw) + ", which learning_map lacks");
        m.raw_names_[raw] = scalar<std::string>(kv.second, "name of raw id " + std::to_string(raw), source);
      }
    }

    if (const YAML::Node ground = root["ground_raw_ids"]) {
      if (!ground.IsSequence()) fail(source, "'ground_raw_ids' must be a list of raw ids");
      for (const YAML::Node& g : ground) {
        const std::uint32_t raw = raw_id(g, source);
        if (!m.knows(raw)) fail(source, "ground raw id " + std::to_string(raw) + " is not in learning_map");
        m.ground_raw_ids_.push_back(static_cast<std::uint16_t>(raw));
      }
      std::sort(m.ground_raw_ids_.begin(), m.ground_raw_ids_.end());
      m.ground_raw_ids_.erase(std::unique(m.ground_raw_ids_.begin(), m.ground_raw_ids_.end()), m.ground_raw_ids_.end());
    }

    for (const auto& kv : root) {
      const std::string key = kv.first.as<std::string>();
      if (key != "dataset" && key != "ignore_id" && key != "classes" && key != "learning_map" && key != "raw_names" &&
          key != "ground_raw_ids")
        fail(source,
             "unknown key '" + key + "' (valid: dataset, ignore_id, classes, learning_map, raw_names, ground_raw_ids)");
    }
    return m;
  } catch (const YAML::Exception& e) {
    fail(source, std::string("invalid YAML: ") + e.what());
  }
}

std::uint16_t LearningMap::map(std::uint32_t raw) const {
  if (raw > kMaxRaw)
    throw Error("raw label " + std::to_string(raw) + " exceeds 65535: strip the instance bits first (semantic_of)");
  if (raw >= train_of_raw_.size() || train_of_raw_[raw] < 0) return ignore_id_;
  return static_cast<std::uint16_t>(train_of_raw_[raw]);
}

std::vector<std::uint16_t> LearningMap::map_all(const std::vector<std::uint16_t>& raw) const {
  std::vector<std::uint16_t> out(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) out[i] = map(raw[i]);
  return out;
}

bool LearningMap::knows(std::uint32_t raw) const { return raw < train_of_raw_.size() && train_of_raw_[raw] >= 0; }

const std::string& LearningMap::class_name(int train_id) const {
  if (train_id < 0 || train_id >= num_classes())
    throw Error(dataset_ + " has no training id " + std::to_string(train_id) + " (0.." +
                std::to_string(num_classes() - 1) + ")");
  return class_names_[static_cast<std::size_t>(train_id)];
}

std::string LearningMap::raw_name(std::uint32_t raw) const { return raw < raw_names_.size() ? raw_names_[raw] : ""; }

bool LearningMap::is_ground(std::uint32_t raw) const {
  return raw <= kMaxRaw &&
         std::binary_search(ground_raw_ids_.begin(), ground_raw_ids_.end(), static_cast<std::uint16_t>(raw));
}

std::vector<std::uint16_t> LearningMap::raw_ids() const {
  std::vector<std::uint16_t> ids;
  for (std::size_t raw = 0; raw < train_of_raw_.size(); ++raw)
    if (train_of_raw_[raw] >= 0) ids.push_back(static_cast<std::uint16_t>(raw));
  return ids;
}

const LearningMap& learning_map(std::string_view dataset) {
  // Parsed on first use; a static initialiser is thread-safe and the maps never change afterwards.
  static const std::array<LearningMap, kBuiltIns.size()> maps = [] {
    std::array<LearningMap, kBuiltIns.size()> m;
    for (std::size_t i = 0; i < kBuiltIns.size(); ++i)
      m[i] = LearningMap::from_yaml(*kBuiltIns[i].yaml, kBuiltIns[i].file);
    return m;
  }();
  for (std::size_t i = 0; i < kBuiltIns.size(); ++i)
    if (kBuiltIns[i].name == dataset) return maps[i];
  std::string names;
  for (const auto& b : kBuiltIns) names += (names.empty() ? "" : ", ") + std::string(b.name);
  throw UsageError("no learning map for dataset '" + std::string(dataset) + "' (known: " + names + ")");
}

std::vector<std::string> learning_map_names() {
  std::vector<std::string> names;
  for (const auto& b : kBuiltIns) names.emplace_back(b.name);
  return names;
}

}  // namespace psa::data
