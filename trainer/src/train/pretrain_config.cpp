#include "psa/trainer/train/pretrain_config.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"

namespace psa::trainer::train {
namespace {


std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// Every key of a PretrainConfig, bound to one instance. Enum fields go through string proxies that sync() writes
// back after parsing; load_proxies() refreshes them before printing.
struct Binding {
  explicit Binding(PretrainConfig& config) : c(config) {
    load_proxies();
    config::Params top;
    top.add("method", &c.method, "pretraining method preset: " + join(method_names()) + " (also with _)");
    top.add_choice("backbone", &c.backbone, minkunet_variant_names(), "MinkUNet variant");
    top.add_choice("lpa", &c.lpa, {"off", "single", "mixed"}, "LiDAR pattern augmentation of one view (= data.lidar_aug)");
    top.add_choice("box_reg", &c.box_reg, {"on", "off"}, "box-regression head (= model.box_regression)");
    sections.emplace_back("", std::move(top));

    PretrainModelConfig& m = c.model;
    config::Params model;
    model.add_choice("pooling", &pooling, {"cluster", "scene"}, "max pooling before the projection: per cluster (SC) or per scene (DC)");
    model.add("temperature", &m.temperature, "InfoNCE temperature (SC 0.04, DC 0.1)");
    model.add("queue_size", &m.queue_size, "MoCo queue length K (SC 65536, DC 8152)");
    model.add("queue_seed", &m.queue_seed, "seed of the queue's initial random keys");
    model.add("embedding", &m.embedding, "projection output size");
    model.add("projection_hidden", &m.projection_hidden, "projection hidden width");
    model.add("dropout", &m.dropout, "dropout on voxel features before pooling");
    model.add("moco_momentum", &m.moco_momentum, "key-encoder EMA momentum");
    model.add("contrastive_weight", &m.contrastive_weight, "weight of InfoNCE in the total loss");
    model.add("box_regression", &m.box_regression, "PSA box-regression head (= box_reg)");
    model.add("box_weight", &m.box_weight, "weight of the box loss (point_box_weight)");
    model.add("smooth_l1_beta", &m.smooth_l1_beta, "smooth-L1 beta of the box and delta losses");
    model.add("box_head_hidden", &m.box_head_hidden, "box head hidden width");
    model.add("anchor_size", &m.anchor_size, "cubic anchor edge, m");
    model.add("key_view_regression_grad", &m.key_view_regression_grad, "key-view box loss also trains the backbone (extra pass)");
    model.add("box_head_foreground_only", &m.box_head_foreground_only,
              "box head on foreground voxels only (true) or on every voxel as the reference code (false)");
    model.add("delta_heads", &m.delta_heads, "sc-delta heads (delta heading and scale)");
    model.add("delta_weight", &m.delta_weight, "weight of the delta loss");
    model.add("delta_hidden", &m.delta_hidden, "delta MLP hidden width");
    model.add("backbone.widths", &m.backbone.widths, "MinkUNet widths: stem, down 1-4, up 1-4 (overrides the variant)");
    model.add("backbone.blocks", &m.backbone.blocks, "residual blocks per down 1-4 and up 1-4 stage");
    model.add("backbone.bn_momentum", &m.backbone.bn_momentum, "BatchNorm momentum");
    model.add("backbone.bn_eps", &m.backbone.bn_eps, "BatchNorm epsilon");
    sections.emplace_back("model.", std::move(model));

    for (auto& section : c.data.bind()) sections.push_back(std::move(section));

    PretrainOptimization& o = c.optim;
    config::Params optim;
    optim.add("lr", &o.sgd.lr, "peak learning rate");
    optim.add("momentum", &o.sgd.momentum, "SGD momentum");
    optim.add("nesterov", &o.sgd.nesterov, "Nesterov momentum");
    optim.add("weight_decay", &o.sgd.weight_decay, "L2 weight decay on every parameter");
    optim.add("eta_min_ratio", &o.eta_min_ratio, "final lr / peak lr of the cosine");
    optim.add_choice("schedule", &o.schedule, {"per_iteration", "per_epoch"}, "when the cosine advances");
    optim.add("warmup_steps", &o.warmup_steps, "linear warm-up steps");
    optim.add("grad_clip", &o.grad_clip, "max gradient L2 norm; <= 0 disables");
    optim.add("epochs", &o.epochs, "passes over the dataset");
    optim.add("batch_size", &o.batch_size, "scenes per step on each rank");
    optim.add("max_steps", &o.max_steps, "total steps; 0 = epochs x iterations per epoch");
    sections.emplace_back("optim.", std::move(optim));

    PretrainRunParams& r = c.run;
    config::Params run;
    run.add("seed", &r.seed, "torch seed: weight init and dropout");
    run.add("checkpoint_every", &r.checkpoint_every, "steps between checkpoints; 0 = only at the end");
    run.add("keep_checkpoints", &r.keep_checkpoints, "step checkpoints kept besides last.ckpt; <= 0 = all");
    run.add("log_every", &r.log_every, "steps between log lines");
    run.add("workers", &r.workers, "data-loader threads");
    run.add("prefetch_batches", &r.prefetch_batches, "batches loaded ahead");
    run.add("device", &r.device, "cpu | cuda | cuda:N");
    run.add("threads", &r.threads, "torch intra-op threads; 0 = all CPUs");
    run.add("init_from", &r.init_from, "checkpoint or run folder whose model state starts this run; empty = random init");
    sections.emplace_back("run.", std::move(run));
  }

  void load_proxies() { pooling = to_string(c.model.pooling); }
  void sync() { c.model.pooling = parse_contrast_pooling(pooling); }

  std::vector<std::pair<std::string, const config::Params*>> views() const {
    std::vector<std::pair<std::string, const config::Params*>> out;
    for (const auto& [prefix, p] : sections) out.emplace_back(prefix, &p);
    return out;
  }

  // Sections as one YAML document; `skip` filters whole sections by prefix.
  std::string yaml(const std::vector<std::string>& skip = {}) {
    load_proxies();
    std::string out;
    for (const auto& [prefix, p] : sections) {
      if (std::find(skip.begin(), skip.end(), prefix) != skip.end()) continue;
      const std::string body = p.to_yaml();
      if (prefix.empty()) {
        out += body;
        continue;
      }
      out += prefix.substr(0, prefix.size() - 1) + ":\n";
      std::istringstream lines(body);
      for (std::string line; std::getline(lines, line);) out += "  " + line + "\n";
    }
    return out;
  }

  PretrainConfig& c;
  std::string pooling;
  std::vector<std::pair<std::string, config::Params>> sections;
};

// Only the entries of `tree` whose key has no dot (the top-level switches).
config::Tree top_level(const config::Tree& tree) {
  config::Tree out;
  for (const auto& [k, e] : tree.entries())
    if (k.find('.') == std::string::npos) out.set(k, e.value, e.source);
  return out;
}

void require(bool ok, const std::string& key, const std::string& rule, const std::string& value) {
  if (!ok) throw UsageError("config key '" + key + "' must be " + rule + ", got " + value);
}

}  // namespace

std::vector<std::string> method_names() { return {"sc", "dc", "psa-sc", "psa-dc", "sc-delta"}; }

std::string canonical_method(const std::string& name) {
  std::string preset = name;
  std::replace(preset.begin(), preset.end(), '-', '_');
  const auto presets = PretrainModelConfig::preset_names();
  if (std::find(presets.begin(), presets.end(), preset) == presets.end())
    throw UsageError("unknown method '" + name + "' (one of: " + join(method_names()) + ")");
  return preset;
}

MinkUNetConfig backbone_variant(const std::string& name) { return minkunet_variant(name, 4); }

void PretrainOptimization::validate() const {
  sgd.validate();
  require(eta_min_ratio >= 0 && eta_min_ratio <= 1, "optim.eta_min_ratio", "in [0, 1]", std::to_string(eta_min_ratio));
  parse_schedule_stepping(schedule);
  require(warmup_steps >= 0, "optim.warmup_steps", ">= 0", std::to_string(warmup_steps));
  require(std::isfinite(grad_clip), "optim.grad_clip", "finite", std::to_string(grad_clip));
  require(epochs >= 1, "optim.epochs", ">= 1", std::to_string(epochs));
  require(batch_size >= 1, "optim.batch_size", ">= 1", std::to_string(batch_size));
  require(max_steps >= 0, "optim.max_steps", ">= 0", std::to_string(max_steps));
}

void PretrainRunParams::validate() const {
  require(checkpoint_every >= 0, "run.checkpoint_every", ">= 0", std::to_string(checkpoint_every));
  require(log_every >= 1, "run.log_every", ">= 1", std::to_string(log_every));
  require(workers >= 0, "run.workers", ">= 0", std::to_string(workers));
  require(prefetch_batches >= 1, "run.prefetch_batches", ">= 1", std::to_string(prefetch_batches));
  require(threads >= 0, "run.threads", ">= 0", std::to_string(threads));
  const bool device_ok = device == "cpu" || device == "cuda" ||
                         (device.rfind("cuda:", 0) == 0 && device.size() > 5 &&
                          std::all_of(device.begin() + 5, device.end(), [](char ch) { return ch >= '0' && ch <= '9'; }));
  require(device_ok, "run.device", "cpu, cuda or cuda:N", "'" + device + "'");
}

void PretrainConfig::validate() const {
  canonical_method(method);
  backbone_variant(backbone);
  model.validate();
  data.validate();
  optim.validate();
  run.validate();
}

std::string PretrainConfig::describe() const {
  PretrainConfig copy = *this;
  Binding b(copy);
  std::string out;
  for (const auto& [prefix, p] : b.sections) {
    std::istringstream lines(p.describe());
    for (std::string line; std::getline(lines, line);) out += prefix + line + "\n";
  }
  return out;
}

std::string PretrainConfig::to_yaml() const {
  PretrainConfig copy = *this;
  return Binding(copy).yaml();
}

std::uint64_t PretrainConfig::trajectory_hash() const {
  PretrainConfig copy = *this;
  std::string text = Binding(copy).yaml({"run."}) + "run.seed: " + std::to_string(run.seed) + "\n";
  // Only when set, so the hashes of runs started before the key existed stay valid for --resume.
  if (!run.init_from.empty()) text += "run.init_from: " + run.init_from + "\n";
  return hash64(text);
}

PretrainConfig resolve_pretrain_config(const config::Tree& tree) {
  PretrainConfig c;
  {
    PretrainConfig scratch;
    const Binding all(scratch);
    config::Params::check_unknown(tree, all.views());
  }
  // Presets first, so explicit keys override them.
  c.method = tree.get("method").value_or("psa-sc");
  const std::string preset = canonical_method(c.method);
  c.model = PretrainModelConfig::preset(preset);
  c.lpa = preset.rfind("psa_", 0) == 0 ? "single" : "off";
  c.box_reg = c.model.box_regression ? "on" : "off";
  c.backbone = tree.get("backbone").value_or("reference");
  c.model.backbone = backbone_variant(c.backbone);

  Binding b(c);
  for (const auto& [prefix, p] : b.sections) p.apply(prefix.empty() ? top_level(tree) : tree, prefix);
  b.sync();

  // The switches are aliases of one field each; both given with different values is ambiguous.
  const auto lidar_aug = tree.get("data.lidar_aug");
  if (lidar_aug && tree.contains("lpa") && *lidar_aug != c.lpa)
    throw UsageError("lpa: " + c.lpa + " contradicts data.lidar_aug: " + *lidar_aug + " (they are the same switch)");
  if (lidar_aug) c.lpa = *lidar_aug;
  c.data.lidar_aug = c.lpa;
  // lpa single|mixed also picks the beam mode (apply_lidar_aug_switch); an explicit beam.mode must agree.
  const auto beam_mode = tree.get("beam.mode");
  if (beam_mode && c.lpa != "off" && *beam_mode != c.lpa)
    throw UsageError("beam.mode: " + *beam_mode + " contradicts lpa: " + c.lpa + " (lpa single|mixed sets the beam mode)");
  if (c.lpa != "off") c.data.two_view.beam.mode = c.lpa;
  const auto box_regression = tree.get("model.box_regression");
  if (box_regression && tree.contains("box_reg") && c.model.box_regression != (c.box_reg == "on"))
    throw UsageError("box_reg: " + c.box_reg + " contradicts model.box_regression: " + *box_regression + " (they are the same switch)");
  if (box_regression) c.box_reg = c.model.box_regression ? "on" : "off";
  c.model.box_regression = c.box_reg == "on";
  c.model.method = preset;
  c.validate();
  return c;
}

std::vector<std::string> config_differences(const std::string& a_yaml, const std::string& b_yaml) {
  const auto a = config::Tree::from_yaml_string(a_yaml, "stored config");
  const auto b = config::Tree::from_yaml_string(b_yaml, "new config");
  std::vector<std::string> out;
  for (const auto& [k, e] : a.entries()) {
    const auto other = b.get(k);
    if (!other) out.push_back(k + ": " + e.value + " -> (absent)");
    else if (*other != e.value) out.push_back(k + ": " + e.value + " -> " + *other);
  }
  for (const auto& [k, e] : b.entries())
    if (!a.contains(k)) out.push_back(k + ": (absent) -> " + e.value);
  return out;
}

}  // namespace psa::trainer::train
