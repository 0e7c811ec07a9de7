#include "psa/augment/pipeline.hpp"

#include <cmath>
#include <functional>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "psa/augment/view_ops.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/config.hpp"

namespace psa::embedded {
extern const std::string_view augment_default_pipeline_yaml;
}

namespace psa::augment {
namespace {

// One configured step: its parameters live in a heap block the Params binding and the action both point to.
class ConfiguredStep final : public ViewStep {
 public:
  std::string op_name;
  double probability = 1.0;  // chance of applying the step
  bool enabled = true;       // false skips it without drawing
  std::shared_ptr<void> storage;
  std::function<void(Scene&, Rng&)> action;
  std::string resolved;

  const std::string& op() const override { return op_name; }
  void apply(Scene& scene, Rng& rng) const override {
    if (!enabled) return;
    if (probability < 1.0 && !rng.chance(probability)) return;
    action(scene, rng);
  }
  std::string describe() const override { return resolved; }
};

struct FlipParams {
  double probability_x = 0.5;  // chance of the x-flip (y -> -y), reference
  double probability_y = 0.5;  // chance of the y-flip (x -> -x), reference
};
struct AngleParams {
  double max_angle_rad = std::numbers::pi / 4;  // angle ~ U(-max, max), radians, reference
};
struct ScaleParams {
  double low = 0.95;   // scale ~ U(low, high), reference
  double high = 1.05;
};
struct OffsetParams {
  double max_offset_m = 0.3;  // offset ~ U(-max, max) per axis, metres, reference
};
struct SparseParams {
  std::size_t max_points = 20;  // boxes with <= this many points are dropped, reference
};
struct NoParams {};

[[noreturn]] void bad(const std::string& where, const std::string& what) { throw UsageError(where + ": " + what); }

void require(bool ok, const std::string& where, const std::string& what) {
  if (!ok) bad(where, what);
}

void check_scale(const ScaleParams& s, const std::string& where) {
  require(std::isfinite(s.low) && std::isfinite(s.high) && s.low > 0 && s.low <= s.high, where,
          "scale range [" + std::to_string(s.low) + ", " + std::to_string(s.high) + "] must be positive and ordered");
}

// Builds the step for `op`, binding its keys; returns nullptr for an unknown op.
std::shared_ptr<ConfiguredStep> make_step(const std::string& op, config::Params& keys) {
  auto step = std::make_shared<ConfiguredStep>();
  step->op_name = op;
  const auto bind = [&]<typename P>(std::function<void(Scene&, Rng&, const P&)> run) {
    auto params = std::make_shared<P>();
    step->storage = params;
    step->action = [params, run](Scene& s, Rng& r) { run(s, r, *params); };
    return params.get();
  };
  if (op == "cuboid_crop") {
    auto* p = bind(std::function<void(Scene&, Rng&, const CuboidCropParams&)>(
        [](Scene& s, Rng& r, const CuboidCropParams& c) { random_cuboid_crop(s, c, r); }));
    keys.add("min_fraction", &p->min_fraction, "smallest crop side, fraction of the xy extent");
    keys.add("max_fraction", &p->max_fraction, "largest crop side, fraction of the xy extent");
    keys.add("min_aspect", &p->min_aspect, "smallest ratio of the two fractions");
    keys.add("max_tries", &p->max_tries, "attempts");
    keys.add("min_points", &p->min_points, "a crop must keep more points than this");
    keys.add("min_cluster_points", &p->min_cluster_points, "a crop must keep at least this many cluster points");
  } else if (op == "world_flip") {
    auto* p = bind(std::function<void(Scene&, Rng&, const FlipParams&)>(
        [](Scene& s, Rng& r, const FlipParams& f) { world_flip(s, f.probability_x, f.probability_y, r); }));
    keys.add("probability_x", &p->probability_x, "chance of the x-flip");
    keys.add("probability_y", &p->probability_y, "chance of the y-flip");
  } else if (op == "world_rotation" || op == "local_rotation") {
    const bool world = op == "world_rotation";
    auto* p = bind(std::function<void(Scene&, Rng&, const AngleParams&)>([world](Scene& s, Rng& r, const AngleParams& a) {
      world ? world_rotation(s, a.max_angle_rad, r) : local_rotation(s, a.max_angle_rad, r);
    }));
    keys.add("max_angle_rad", &p->max_angle_rad, "angle ~ U(-max, max), radians");
  } else if (op == "world_scaling" || op == "local_scaling") {
    const bool world = op == "world_scaling";
    auto* p = bind(std::function<void(Scene&, Rng&, const ScaleParams&)>([world](Scene& s, Rng& r, const ScaleParams& a) {
      world ? world_scaling(s, a.low, a.high, r) : local_scaling(s, a.low, a.high, r);
    }));
    keys.add("low", &p->low, "smallest scale");
    keys.add("high", &p->high, "largest scale");
  } else if (op == "local_translation") {
    auto* p = bind(std::function<void(Scene&, Rng&, const OffsetParams&)>(
        [](Scene& s, Rng& r, const OffsetParams& o) { local_translation(s, o.max_offset_m, r); }));
    keys.add("max_offset_m", &p->max_offset_m, "offset ~ U(-max, max) per axis, metres");
  } else if (op == "drop_cuboids") {
    auto* p = bind(std::function<void(Scene&, Rng&, const DropCuboidsParams&)>(
        [](Scene& s, Rng& r, const DropCuboidsParams& d) { drop_cuboids(s, d, r); }));
    keys.add("max_cuboids", &p->max_cuboids, "at most this many cuboids");
    keys.add("continue_probability", &p->continue_probability, "chance of one more cuboid");
    keys.add("min_fraction", &p->min_fraction, "smallest cuboid side, fraction of the xyz extent");
    keys.add("max_fraction", &p->max_fraction, "largest cuboid side, fraction of the xyz extent");
  } else if (op == "wrap_headings") {
    bind(std::function<void(Scene&, Rng&, const NoParams&)>([](Scene& s, Rng&, const NoParams&) { wrap_headings(s); }));
  } else if (op == "drop_sparse_boxes") {
    auto* p = bind(std::function<void(Scene&, Rng&, const SparseParams&)>(
        [](Scene& s, Rng&, const SparseParams& a) { drop_sparse_boxes(s, a.max_points); }));
    keys.add("max_points", &p->max_points, "boxes with at most this many points are dropped");
  } else {
    return nullptr;
  }
  keys.add("probability", &step->probability, "chance of applying the step");
  keys.add("enabled", &step->enabled, "false skips the step");
  return step;
}

// Range checks after the keys are applied; `where` names the file and the step.
void validate_step(const ConfiguredStep& step, const std::string& where) {
  require(step.probability >= 0 && step.probability <= 1, where,
          "probability " + std::to_string(step.probability) + " is outside [0, 1]");
  const std::string& op = step.op_name;
  if (op == "cuboid_crop") {
    const auto& p = *static_cast<const CuboidCropParams*>(step.storage.get());
    require(p.min_fraction > 0 && p.min_fraction <= p.max_fraction && p.max_fraction <= 1, where,
            "fractions [" + std::to_string(p.min_fraction) + ", " + std::to_string(p.max_fraction) +
                "] must satisfy 0 < min <= max <= 1");
    require(p.min_aspect >= 0 && p.min_aspect <= 1, where, "min_aspect " + std::to_string(p.min_aspect) + " is outside [0, 1]");
    require(p.max_tries >= 1, where, "max_tries " + std::to_string(p.max_tries) + " must be >= 1");
  } else if (op == "world_flip") {
    const auto& p = *static_cast<const FlipParams*>(step.storage.get());
    require(p.probability_x >= 0 && p.probability_x <= 1 && p.probability_y >= 0 && p.probability_y <= 1, where,
            "flip probabilities must be in [0, 1]");
  } else if (op == "world_rotation" || op == "local_rotation") {
    const auto& p = *static_cast<const AngleParams*>(step.storage.get());
    require(std::isfinite(p.max_angle_rad) && p.max_angle_rad >= 0, where,
            "max_angle_rad " + std::to_string(p.max_angle_rad) + " must be finite and >= 0");
  } else if (op == "world_scaling" || op == "local_scaling") {
    check_scale(*static_cast<const ScaleParams*>(step.storage.get()), where);
  } else if (op == "local_translation") {
    const auto& p = *static_cast<const OffsetParams*>(step.storage.get());
    require(std::isfinite(p.max_offset_m) && p.max_offset_m >= 0, where,
            "max_offset_m " + std::to_string(p.max_offset_m) + " must be finite and >= 0");
  } else if (op == "drop_cuboids") {
    const auto& p = *static_cast<const DropCuboidsParams*>(step.storage.get());
    require(p.max_cuboids >= 0, where, "max_cuboids " + std::to_string(p.max_cuboids) + " must be >= 0");
    require(p.continue_probability >= 0 && p.continue_probability <= 1, where, "continue_probability must be in [0, 1]");
    require(p.min_fraction > 0 && p.min_fraction <= p.max_fraction && p.max_fraction <= 1, where,
            "fractions [" + std::to_string(p.min_fraction) + ", " + std::to_string(p.max_fraction) +
                "] must satisfy 0 < min <= max <= 1");
  }
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

std::vector<std::string> ViewPipeline::known_ops() {
  return {"cuboid_crop",    "world_flip",     "world_rotation", "world_scaling",    "local_translation",
          "local_rotation", "local_scaling",  "drop_cuboids",   "wrap_headings",    "drop_sparse_boxes"};
}

ViewPipeline ViewPipeline::from_yaml(std::string_view yaml, const std::string& source, const std::string& key) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw UsageError(source + ": YAML error: " + e.what());
  }
  const YAML::Node list = root.IsMap() ? root[key] : YAML::Node();
  if (!list || !list.IsSequence()) throw UsageError(source + ": expected a list under '" + key + "'");
  ViewPipeline pipeline;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string where = source + ": " + key + "[" + std::to_string(i) + "]";
    const YAML::Node item = list[i];
    if (!item.IsMap() || !item["op"] || !item["op"].IsScalar()) bad(where, "each step needs 'op: NAME'");
    const std::string op = item["op"].as<std::string>();
    config::Params keys;
    auto step = make_step(op, keys);
    if (!step) bad(where, "unknown op '" + op + "'; known: " + join(known_ops()));
    config::Tree tree;
    for (const auto& kv : item) {
      const std::string k = kv.first.as<std::string>();
      if (k == "op") continue;
      if (!kv.second.IsScalar()) bad(where, "value of '" + k + "' must be a scalar");
      tree.set(k, kv.second.as<std::string>(), where);
    }
    try {
      keys.apply(tree);
    } catch (const Error& e) {
      bad(where + " (" + op + ")", e.message());
    }
    validate_step(*step, where + " (" + op + ")");
    std::ostringstream d;
    d << op << (step->enabled ? "" : " (disabled)") << ": " << keys.to_yaml();
    step->resolved = d.str();
    pipeline.steps_.push_back(step);
  }
  return pipeline;
}

ViewPipeline ViewPipeline::from_file(const std::filesystem::path& path) {
  return from_yaml(read_file(path), path.string());
}

ViewPipeline ViewPipeline::reference() {
  return from_yaml(embedded::augment_default_pipeline_yaml, "augment/configs/default.yaml");
}

void ViewPipeline::apply(Scene& scene, Rng& rng) const {
  check_scene(scene, "view augmentation");
  for (const auto& step : steps_) step->apply(scene, rng);
}

std::vector<std::string> ViewPipeline::ops() const {
  std::vector<std::string> out;
  for (const auto& s : steps_) out.push_back(s->op());
  return out;
}

std::string ViewPipeline::describe() const {
  std::string out;
  for (const auto& s : steps_) out += s->describe() + "\n";
  return out;
}

}  // namespace psa::augment
