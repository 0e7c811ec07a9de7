#include "psa/trainer/ssl/pretrain_model_config.hpp"

#include <cmath>
#include <sstream>

#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

void require(bool ok, const std::string& field, const std::string& rule, const std::string& value) {
  if (!ok) throw UsageError("pretrain model " + field + " must be " + rule + ", got " + value);
}

void require_finite_non_negative(double v, const std::string& field) { require(std::isfinite(v) && v >= 0.0, field, ">= 0 and finite", std::to_string(v)); }

}  // namespace

ContrastPooling parse_contrast_pooling(const std::string& name) {
  if (name == "cluster") return ContrastPooling::cluster;
  if (name == "scene") return ContrastPooling::scene;
  throw UsageError("unknown contrastive pooling '" + name + "' (choices: cluster, scene)");
}

std::string to_string(ContrastPooling pooling) { return pooling == ContrastPooling::cluster ? "cluster" : "scene"; }

PretrainModelConfig PretrainModelConfig::sc() {
  PretrainModelConfig c;
  c.method = "sc";
  c.box_regression = false;
  return c;
}

PretrainModelConfig PretrainModelConfig::psa_sc() {
  PretrainModelConfig c;
  c.method = "psa_sc";
  return c;
}

PretrainModelConfig PretrainModelConfig::dc() {
  PretrainModelConfig c = sc();
  c.method = "dc";
  c.pooling = ContrastPooling::scene;
  c.temperature = 0.1;
  c.queue_size = 8152;
  return c;
}

PretrainModelConfig PretrainModelConfig::psa_dc() {
  PretrainModelConfig c = dc();
  c.method = "psa_dc";
  c.box_regression = true;
  return c;
}

PretrainModelConfig PretrainModelConfig::sc_delta() {
  PretrainModelConfig c = sc();
  c.method = "sc_delta";
  c.delta_heads = true;
  return c;
}

std::vector<std::string> PretrainModelConfig::preset_names() { return {"sc", "psa_sc", "dc", "psa_dc", "sc_delta"}; }

PretrainModelConfig PretrainModelConfig::preset(const std::string& name) {
  if (name == "sc") return sc();
  if (name == "psa_sc") return psa_sc();
  if (name == "dc") return dc();
  if (name == "psa_dc") return psa_dc();
  if (name == "sc_delta") return sc_delta();
  throw UsageError("unknown pretraining method '" + name + "' (choices: sc, psa_sc, dc, psa_dc, sc_delta)");
}

void PretrainModelConfig::validate() const {
  require(std::isfinite(temperature) && temperature > 0.0, "temperature", "positive and finite", std::to_string(temperature));
  require(queue_size >= 1, "queue_size", ">= 1", std::to_string(queue_size));
  require(embedding >= 1, "embedding", ">= 1", std::to_string(embedding));
  require(projection_hidden >= 1, "projection_hidden", ">= 1", std::to_string(projection_hidden));
  require(dropout >= 0.0 && dropout < 1.0, "dropout", "in [0, 1)", std::to_string(dropout));
  require(moco_momentum >= 0.0 && moco_momentum <= 1.0, "moco_momentum", "in [0, 1]", std::to_string(moco_momentum));
  require_finite_non_negative(contrastive_weight, "contrastive_weight");
  require_finite_non_negative(box_weight, "box_weight");
  require_finite_non_negative(smooth_l1_beta, "smooth_l1_beta");
  require_finite_non_negative(delta_weight, "delta_weight");
  require(box_head_hidden >= 1, "box_head_hidden", ">= 1", std::to_string(box_head_hidden));
  require(delta_hidden >= 1, "delta_hidden", ">= 1", std::to_string(delta_hidden));
  require(std::isfinite(anchor_size) && anchor_size > 0.0, "anchor_size", "positive and finite", std::to_string(anchor_size));
  require(backbone.in_channels >= 3, "backbone.in_channels", ">= 3 (x, y, z are the box anchors)", std::to_string(backbone.in_channels));
  backbone.validate();
}

std::string PretrainModelConfig::describe() const {
  std::ostringstream s;
  s << method << ": " << to_string(pooling) << " pooling, tau " << temperature << ", queue " << queue_size << ", embedding " << embedding << ", box "
    << (box_regression ? "on (weight " + std::to_string(box_weight) + ")" : std::string("off")) << ", delta "
    << (delta_heads ? "on (weight " + std::to_string(delta_weight) + ")" : std::string("off")) << ", backbone " << backbone.describe();
  return s.str();
}

}  // namespace psa::trainer
