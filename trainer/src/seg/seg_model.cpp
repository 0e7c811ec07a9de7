#include "psa/trainer/seg/seg_model.hpp"

#include <ATen/ATen.h>
#include <torch/serialize/archive.h>

#include <cmath>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "../archive_format.hpp"

namespace psa::trainer::seg {

namespace {

constexpr const char* kFormat = "psa-ssl/segmodel";
constexpr const char* kWhat = "segmentation model";

ErrorContext in_file(const std::filesystem::path& file) { return {file.string(), ""}; }

torch::serialize::InputArchive open_archive(const std::filesystem::path& file) {
  return archive::open(file, kFormat, kSegModelVersion, kWhat);
}

SegModelConfig read_config(torch::serialize::InputArchive& archive, const std::filesystem::path& file) {
  torch::serialize::InputArchive config;
  if (!archive.try_read("config", config)) throw Error("segmentation model has no 'config' section", in_file(file));
  SegModelConfig c;
  c.backbone = archive::read_backbone_config(config, file, kWhat);
  try {
    c.num_classes = static_cast<int>(archive::read_value(config, "num_classes", file, kWhat).toInt());
    c.dataset = archive::read_value(config, "dataset", file, kWhat).toStringRef();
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
  archive::write_header(archive, kFormat, kSegModelVersion);
  torch::serialize::OutputArchive config;
  archive::write_backbone_config(config, c.backbone);
  config.write("num_classes", c10::IValue(static_cast<std::int64_t>(c.num_classes)));
  config.write("dataset", c10::IValue(c.dataset));
  archive.write("config", config);
  archive::write_with_model(archive, model, file, kWhat);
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
