#include "psa/trainer/minkunet.hpp"

#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

constexpr int kStages = 4;  // down stages, and as many up stages

std::string join(const std::vector<int>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

}  // namespace

MinkUNetConfig MinkUNetConfig::reference(int in_channels) {
  MinkUNetConfig c;
  c.in_channels = in_channels;
  return c;
}

MinkUNetConfig MinkUNetConfig::minkunet14(int in_channels) {
  MinkUNetConfig c = reference(in_channels);
  c.blocks = {1, 1, 1, 1, 1, 1, 1, 1};
  return c;
}

MinkUNetConfig MinkUNetConfig::cpu(int in_channels) {
  MinkUNetConfig c = minkunet14(in_channels);
  c.widths = {16, 16, 32, 64, 128, 128, 64, 48, 48};
  return c;
}

MinkUNetConfig MinkUNetConfig::tiny(int in_channels) {
  MinkUNetConfig c = minkunet14(in_channels);
  c.widths = {8, 8, 16, 16, 16, 16, 16, 8, 8};
  return c;
}

std::vector<std::string> minkunet_variant_names() { return {"reference", "minkunet14", "cpu", "tiny"}; }

MinkUNetConfig minkunet_variant(const std::string& name, int in_channels) {
  if (name == "reference") return MinkUNetConfig::reference(in_channels);
  if (name == "minkunet14") return MinkUNetConfig::minkunet14(in_channels);
  if (name == "cpu") return MinkUNetConfig::cpu(in_channels);
  if (name == "tiny") return MinkUNetConfig::tiny(in_channels);
  std::string names;
  for (const std::string& n : minkunet_variant_names()) names += (names.empty() ? "" : ", ") + n;
  throw UsageError("unknown backbone '" + name + "' (one of: " + names + ")");
}

void MinkUNetConfig::validate() const {
  if (in_channels < 1) throw UsageError("MinkUNet in_channels must be >= 1, got " + std::to_string(in_channels));
  if (widths.size() != 2 * kStages + 1) throw UsageError("MinkUNet widths needs 9 entries (stem, 4 down, 4 up), got " + join(widths));
  if (blocks.size() != 2 * kStages) throw UsageError("MinkUNet blocks needs 8 entries (4 down, 4 up), got " + join(blocks));
  for (int w : widths)
    if (w < 1) throw UsageError("MinkUNet widths must be >= 1, got " + join(widths));
  for (int b : blocks)
    if (b < 1) throw UsageError("MinkUNet blocks must be >= 1, got " + join(blocks));
  if (!(bn_momentum >= 0 && bn_momentum <= 1)) throw UsageError("MinkUNet bn_momentum must lie in [0, 1], got " + std::to_string(bn_momentum));
  if (!(bn_eps > 0)) throw UsageError("MinkUNet bn_eps must be > 0, got " + std::to_string(bn_eps));
}

std::string MinkUNetConfig::describe() const {
  return "in " + std::to_string(in_channels) + ", widths " + join(widths) + ", blocks " + join(blocks);
}

MinkUNetImpl::MinkUNetImpl(MinkUNetConfig config) : config_(std::move(config)) {
  config_.validate();
  const auto& w = config_.widths;
  const double m = config_.bn_momentum, e = config_.bn_eps;
  const SparseConvParams k3{3, 1, 1, false}, down{2, 2, 1, false}, up{2, 2, 1, true};
  stem1_ = register_module("stem1", std::make_shared<ConvBnImpl>(config_.in_channels, w[0], k3, true, m, e));
  stem2_ = register_module("stem2", std::make_shared<ConvBnImpl>(w[0], w[0], k3, true, m, e));

  int channels = w[0];
  for (int i = 0; i < kStages; ++i) {
    const std::string name = "down" + std::to_string(i + 1);
    down_.push_back(register_module(name, std::make_shared<ConvBnImpl>(channels, channels, down, true, m, e)));
    down_blocks_.emplace_back();
    for (int b = 0; b < config_.blocks[static_cast<std::size_t>(i)]; ++b) {
      const int out = w[static_cast<std::size_t>(i + 1)];
      down_blocks_.back().push_back(register_module(name + "_block" + std::to_string(b + 1), std::make_shared<ResidualBlockImpl>(channels, out, m, e)));
      channels = out;
    }
  }
  for (int i = 0; i < kStages; ++i) {
    const std::string name = "up" + std::to_string(i + 1);
    const int out = w[static_cast<std::size_t>(kStages + 1 + i)];
    const int skip = w[static_cast<std::size_t>(kStages - 1 - i)];  // up1 joins down3's output, ..., up4 the stem's
    up_.push_back(register_module(name, std::make_shared<ConvBnImpl>(channels, out, up, true, m, e)));
    up_blocks_.emplace_back();
    channels = out + skip;
    for (int b = 0; b < config_.blocks[static_cast<std::size_t>(kStages + i)]; ++b) {
      up_blocks_.back().push_back(register_module(name + "_block" + std::to_string(b + 1), std::make_shared<ResidualBlockImpl>(channels, out, m, e)));
      channels = out;
    }
  }
}

SparseTensor MinkUNetImpl::forward(const SparseTensor& input) {
  if (!input.defined()) throw Error("MinkUNet forward on an undefined sparse tensor");
  if (input.channels() != config_.in_channels)
    throw Error("MinkUNet expects " + std::to_string(config_.in_channels) + " input channels, got " + std::to_string(input.channels()));
  std::vector<SparseTensor> skips;  // stem, down1, down2, down3 outputs
  SparseTensor x = stem2_->forward(stem1_->forward(input));
  for (int i = 0; i < kStages; ++i) {
    skips.push_back(x);
    x = down_[static_cast<std::size_t>(i)]->forward(x);
    for (auto& block : down_blocks_[static_cast<std::size_t>(i)]) x = block->forward(x);
  }
  for (int i = 0; i < kStages; ++i) {
    x = up_[static_cast<std::size_t>(i)]->forward(x);
    x = cat_features({x, skips[static_cast<std::size_t>(kStages - 1 - i)]});
    for (auto& block : up_blocks_[static_cast<std::size_t>(i)]) x = block->forward(x);
  }
  return x;
}

std::int64_t MinkUNetImpl::parameter_count() const {
  std::int64_t n = 0;
  for (const at::Tensor& p : parameters()) n += p.numel();
  return n;
}

}  // namespace psa::trainer
