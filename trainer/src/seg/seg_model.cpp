#include "psa/trainer/seg/seg_model.hpp"

#include <ATen/ATen.h>
#include <torch/serialize/archive.h>

#include <cmath>
#include <sstream>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"

namespace psa::trainer::seg {

namespace {

constexpr const char* kFormat = "psa-ssl/segmodel";

std::vector<std::int64_t> to_int64(const std::vector<int>& v) { return {v.begin(), v.end()}; }

std::vector<int> to_int(const std::vector<std::int64_t>& v) {
  std::vector<int> out;
  for (std::int64_t x : v) out.push_back(static_cast<int>(x));
  return out;
}

ErrorContext in_file(const std::filesystem::path& file) { return {file.string(), ""}; }

c10::IValue read_value(torch::serialize::InputArchive& archive, const std::string& key, const std::filesystem::path& file) {
  c10::IValue value;
  if (!archive.try_read(key, value)) throw Error("segmentation model has no '" + key + "' entry", in_file(file));
  return value;
}

torch::serialize::InputArchive open_archive(const std::filesystem::path& file) {
  const std::string bytes = read_file(file);
  torch::serialize::InputArchive archive;
  try {
    std::istringstream in(bytes);
    archive.load_from(in);
  } catch (const std::exception& e) {
    throw Error("cannot read segmentation model (" + std::to_string(bytes.size()) + " bytes; truncated or not a libtorch archive): " +
                    std::string(e.what()).substr(0, 200),
                in_file(file));
  }
  const c10::IValue format = read_value(archive, "format", file);
  if (!format.isString() || format.toStringRef() != kFormat)
    throw Error("file format is not '" + std::string(kFormat) + "'" +
                    (format.isString() ? " (it is '" + format.toStringRef() + "')" : std::string()),
                in_file(file));
  const c10::IValue version = read_value(archive, "version", file);
  if (!version.isInt() || version.toInt() < 1 || version.toInt() > kSegModelVersion)
    throw Error("segmentation model layout version " + (version.isInt() ? std::to_string(version.toInt()) : std::string("?")) +
                    " is not supported by this build (reads 1.." + std::to_string(kSegModelVersion) + ")",
                in_file(file));
  return archive;
}

SegModelConfig read_config(torch::serialize::InputArchive& archive, const std::filesystem::path& file) {
  torch::serialize::InputArchive config;
  if (!archive.try_read("config", config)) throw Error("segmentation model has no 'config' section", in_file(file));
  SegModelConfig c;
  try {
    c.backbone.in_channels = static_cast<int>(read_value(config, "in_channels", file).toInt());
    c.backbone.widths = to_int(read_value(config, "widths", file).toIntVector());
    c.backbone.blocks = to_int(read_value(config, "blocks", file).toIntVector());
    c.backbone.bn_momentum = read_value(config, "bn_momentum", file).toDouble();
    c.backbone.bn_eps = read_value(config, "bn_eps", file).toDouble();
    c.num_classes = static_cast<int>(read_value(config, "num_classes", file).toInt());
    c.dataset = read_value(config, "dataset", file).toStringRef();
  } catch (const c10::Error& e) {
    throw Error("segmentation model config has a malformed entry: " + std::string(e.what_without_backtrace()).substr(0, 200), in_file(file));
  }
  try {
    c.validate();
  } catch (const Error& e) {
    throw Error("segmentation model config is invalid: " + e.message(), in_file(file));
  }
  return c;
}

}  // namespace

void SegModelConfig::validate() const {
  backbone.validate();
  if (num_classes < 2) throw UsageError("segmentation needs >= 2 classes (incl. ignore), got " + std::to_string(num_classes));
  if (dataset.empty()) throw UsageError("segmentation model needs a dataset (learning-map) name");
}

SegModelImpl::SegModelImpl(SegModelConfig config) : config_(std::move(config)) {
  config_.validate();
  backbone_ = register_module("backbone", MinkUNet(config_.backbone));
  const std::int64_t in = backbone_->output_channels();
  const double bound = 1.0 / std::sqrt(static_cast<double>(in));
  head_weight_ = register_parameter("head_weight", at::empty({config_.num_classes, in}).uniform_(-bound, bound));
  head_bias_ = register_parameter("head_bias", at::empty({config_.num_classes}).uniform_(-bound, bound));
}

at::Tensor SegModelImpl::forward(const SparseTensor& input) {
  const SparseTensor features = backbone_->forward(input);
  return at::linear(features.features(), head_weight_, head_bias_);
}

void load_pretrained_backbone(SegModelImpl& model, const std::filesystem::path& checkpoint) {
  load_checkpoint(*model.backbone(), checkpoint);
}

void save_seg_model(const SegModelImpl& model, const std::filesystem::path& file) {
  const SegModelConfig& c = model.config();
  torch::serialize::OutputArchive archive;
  archive.write("format", c10::IValue(std::string(kFormat)));
  archive.write("version", c10::IValue(kSegModelVersion));
  torch::serialize::OutputArchive config;
  config.write("in_channels", c10::IValue(static_cast<std::int64_t>(c.backbone.in_channels)));
  config.write("widths", c10::IValue(to_int64(c.backbone.widths)));
  config.write("blocks", c10::IValue(to_int64(c.backbone.blocks)));
  config.write("bn_momentum", c10::IValue(c.backbone.bn_momentum));
  config.write("bn_eps", c10::IValue(c.backbone.bn_eps));
  config.write("num_classes", c10::IValue(static_cast<std::int64_t>(c.num_classes)));
  config.write("dataset", c10::IValue(c.dataset));
  archive.write("config", config);
  torch::serialize::OutputArchive weights;
  model.save(weights);
  archive.write("model", weights);
  std::ostringstream out;
  try {
    archive.save_to(out);
  } catch (const std::exception& e) {
    throw Error("cannot serialise the segmentation model: " + std::string(e.what()).substr(0, 200), in_file(file));
  }
  write_file_atomic(file, out.str());
}

SegModelConfig read_seg_model_config(const std::filesystem::path& file) {
  torch::serialize::InputArchive archive = open_archive(file);
  return read_config(archive, file);
}

void load_seg_model_weights(SegModelImpl& model, const std::filesystem::path& file) {
  torch::serialize::InputArchive archive = open_archive(file);
  const SegModelConfig stored = read_config(archive, file);
  if (!(stored == model.config()))
    throw Error("file holds a " + std::to_string(stored.num_classes) + "-class " + stored.dataset + " model with backbone " +
                    stored.backbone.describe() + ", the model is " + std::to_string(model.config().num_classes) + "-class " +
                    model.config().dataset + " with " + model.config().backbone.describe(),
                in_file(file));
  torch::serialize::InputArchive weights;
  if (!archive.try_read("model", weights)) throw Error("segmentation model has no 'model' section", in_file(file));
  try {
    model.load(weights);
  } catch (const c10::Error& e) {
    throw Error("stored weights do not fit the model: " + std::string(e.what_without_backtrace()).substr(0, 300), in_file(file));
  }
}

SegModel load_seg_model(const std::filesystem::path& file) {
  SegModel model(read_seg_model_config(file));
  load_seg_model_weights(*model, file);
  return model;
}

}  // namespace psa::trainer::seg
