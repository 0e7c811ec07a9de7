#pragma once
// A view-augmentation pipeline: an ordered list of steps, each with its parameters and a probability, read from
// a YAML list so experiments can reorder, tune or disable steps without a rebuild:
//
//   view_augmentations:
//     - {op: cuboid_crop, min_points: 20000}
//     - {op: world_flip, probability_x: 0.5, probability_y: 0.5}
//     - {op: world_rotation, enabled: false}
//
// Every step also takes `probability` (applied with that chance, default 1) and `enabled` (default true).
// configs/default.yaml (compiled in) is the order of the PSA-SSL reference loader's final pretraining config.
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "psa/augment/random.hpp"
#include "psa/augment/scene.hpp"

namespace psa::augment {

class ViewStep {
 public:
  virtual ~ViewStep() = default;
  virtual const std::string& op() const = 0;
  virtual void apply(Scene& scene, Rng& rng) const = 0;
  // The resolved parameters as "key: value" lines, for logs.
  virtual std::string describe() const = 0;
};

class ViewPipeline {
 public:
  // Parses the list under `key` of a YAML document. Throws psa::UsageError naming `source`, the step index and
  // the valid ops or keys on an unknown op or key, or an out-of-range value.
  static ViewPipeline from_yaml(std::string_view yaml, const std::string& source,
                                const std::string& key = "view_augmentations");
  static ViewPipeline from_file(const std::filesystem::path& path);
  // The compiled-in reference pipeline (configs/default.yaml).
  static ViewPipeline reference();
  // The ops a YAML list may name.
  static std::vector<std::string> known_ops();

  // Runs the enabled steps in order. Throws psa::Error on an invalid scene.
  void apply(Scene& scene, Rng& rng) const;

  std::vector<std::string> ops() const;
  std::string describe() const;

 private:
  std::vector<std::shared_ptr<const ViewStep>> steps_;
};

}  // namespace psa::augment
