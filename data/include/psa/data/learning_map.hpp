#pragma once
// Learning maps: raw dataset class ids -> training ids, class names, ignore id and the ground classes.
// The tables are data (data/maps/*.yaml), compiled into psa_data and parsed with yaml-cpp at first use.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace psa::data {

class LearningMap {
 public:
  // Parses a map in the data/maps/*.yaml layout; `source` names it in errors. Throws psa::Error if a key is
  // missing, an id is out of range, a raw id appears twice or a training id has no class name.
  static LearningMap from_yaml(std::string_view yaml, const std::string& source);

  const std::string& dataset() const { return dataset_; }
  // Training id of a raw semantic id; raw ids absent from the table map to ignore_id(). Throws psa::Error for
  // raw > 65535, which means instance bits were left in (pass semantic_of(label)).
  std::uint16_t map(std::uint32_t raw) const;
  // Maps a whole label array.
  std::vector<std::uint16_t> map_all(const std::vector<std::uint16_t>& raw) const;
  // True if the table lists `raw`.
  bool knows(std::uint32_t raw) const;

  // Training ids are 0 .. num_classes() - 1, ignore_id() included.
  int num_classes() const { return static_cast<int>(class_names_.size()); }
  std::uint16_t ignore_id() const { return ignore_id_; }
  // Throws psa::Error for an id outside 0 .. num_classes() - 1.
  const std::string& class_name(int train_id) const;
  const std::vector<std::string>& class_names() const { return class_names_; }
  // Name of a raw id, or "" when the table has none.
  std::string raw_name(std::uint32_t raw) const;

  // Raw ids that count as ground (SemanticKITTI: 40, 44, 48, 49, 60, 72), ascending.
  const std::vector<std::uint16_t>& ground_raw_ids() const { return ground_raw_ids_; }
  bool is_ground(std::uint32_t raw) const;
  // Raw ids listed in the table, ascending.
  std::vector<std::uint16_t> raw_ids() const;

 private:
  std::string dataset_;
  std::uint16_t ignore_id_ = 0;
  std::vector<std::string> class_names_;
  std::vector<std::int32_t> train_of_raw_;  // indexed by raw id; -1 where the table has no entry
  std::vector<std::string> raw_names_;      // indexed by raw id; "" where unnamed
  std::vector<std::uint16_t> ground_raw_ids_;
};

// The built-in map of a dataset: "semantickitti", "nuscenes" or "waymo". Parsed once, thread-safe.
// Throws psa::UsageError listing the names for anything else.
const LearningMap& learning_map(std::string_view dataset);
// Names accepted by learning_map().
std::vector<std::string> learning_map_names();

}  // namespace psa::data
