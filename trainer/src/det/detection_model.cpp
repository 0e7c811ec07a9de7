#include "psa/trainer/det/detection_model.hpp"

#include <ATen/ATen.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>

#include <c10/util/Exception.h>

#include <cmath>
#include <string>

#include <torch/serialize/archive.h>

#include "../archive_format.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"

namespace psa::trainer::det {

namespace {

constexpr std::int64_t kBevGeometryChannels = 3;  // highest z, minus the lowest z, occupancy

// libtorch 1.13 prints "index_reduce() is in beta" on first use; the operator is what we need (a differentiable
// amax), so that one line is dropped and every other warning passes to the previous handler.
class BetaWarningFilter : public c10::WarningHandler {
 public:
  explicit BetaWarningFilter(c10::WarningHandler* next) : next_(next) {}
  void process(const c10::SourceLocation& where, const std::string& message, bool verbatim) override {
    if (message.find("index_reduce() is in beta") != std::string::npos) return;
    if (next_) next_->process(where, message, verbatim);
  }

 private:
  c10::WarningHandler* next_;
};

}  // namespace

at::Tensor scatter_to_bev(const at::Tensor& features, const at::Tensor& xy, const at::Tensor& frame_of, std::int64_t frames, const BevGrid& grid) {
  grid.validate();
  if (!features.defined() || features.dim() != 2) throw Error("BEV scatter features must be [N, C]");
  const std::int64_t n = features.size(0), channels = features.size(1);
  if (!xy.defined() || xy.dim() != 2 || xy.size(0) != n || xy.size(1) != 2)
    throw Error("BEV scatter xy must be [" + std::to_string(n) + ", 2], got " + (xy.defined() ? c10::str(xy.sizes()) : std::string("undefined")));
  if (!frame_of.defined() || frame_of.dim() != 1 || frame_of.size(0) != n)
    throw Error("BEV scatter frame_of must have " + std::to_string(n) + " entries");
  if (frames < 1) throw UsageError("BEV scatter needs at least one frame, got " + std::to_string(frames));
  const std::int64_t rows = grid.rows(), cols = grid.cols();
  const at::Tensor row = at::floor((xy.select(1, 0).detach().to(at::kDouble) - grid.x_min) / grid.cell).to(at::kLong);
  const at::Tensor col = at::floor((xy.select(1, 1).detach().to(at::kDouble) - grid.y_min) / grid.cell).to(at::kLong);
  const at::Tensor frame = frame_of.to(row.device());
  const at::Tensor inside = row.ge(0).logical_and(row.lt(rows)).logical_and(col.ge(0)).logical_and(col.lt(cols))
                                .logical_and(frame.ge(0)).logical_and(frame.lt(frames));
  const at::Tensor kept = at::nonzero(inside).squeeze(1);
  const at::Tensor cell = (frame.index_select(0, kept) * rows + row.index_select(0, kept)) * cols + col.index_select(0, kept);
  at::Tensor map = at::zeros({frames * rows * cols, channels}, features.options());
  BetaWarningFilter filter(c10::Warning::get_warning_handler());
  const c10::Warning::WarningHandlerGuard quiet(&filter);
  // amax without the initial zeros, so negative features survive; empty cells stay 0.
  map = map.index_reduce(0, cell.to(features.device()), features.index_select(0, kept.to(features.device())), "amax", /*include_self=*/false);
  // The map is built cell-major, which is channels-last: kept so (no NCHW copy), the 2-D convolutions take
  // libtorch's channels-last kernels (bench_detect with 64-channel heads: prediction 1.62x -> 1.46-1.50x the backbone forward).
  return map.reshape({frames, rows, cols, channels}).permute({0, 3, 1, 2}).contiguous(at::MemoryFormat::ChannelsLast);
}

void DetectionModelConfig::validate() const {
  if (classes.empty()) throw UsageError("detection model needs at least one class");
  for (const std::string& c : classes)
    if (c.empty() || c.find(',') != std::string::npos) throw UsageError("detection class name '" + c + "' must be non-empty without commas");
  if (bev_channels < 1) throw UsageError("detection model bev_channels must be >= 1, got " + std::to_string(bev_channels));
  if (bev_layers < 0) throw UsageError("detection model bev_layers must be >= 0, got " + std::to_string(bev_layers));
  if (head_channels < 0) throw UsageError("detection model head_channels must be >= 0, got " + std::to_string(head_channels));
  if (!(heatmap_prior > 0 && heatmap_prior < 1)) throw UsageError("detection model heatmap_prior must lie in (0, 1), got " + std::to_string(heatmap_prior));
  grid.validate();
}

DetectionModelImpl::DetectionModelImpl(DetectionModelConfig config) : config_(std::move(config)) {
  config_.validate();
  backbone_ = register_module("backbone", MinkUNet(config_.backbone));
  trunk_ = register_module("trunk", torch::nn::Sequential());
  std::int64_t in = backbone_->output_channels() + (config_.bev_geometry ? kBevGeometryChannels : 0);
  for (int k = 0; k < config_.bev_layers; ++k) {
    trunk_->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(in, config_.bev_channels, 3).padding(1).bias(false)));
    trunk_->push_back(torch::nn::BatchNorm2d(config_.bev_channels));
    trunk_->push_back(torch::nn::ReLU());
    in = config_.bev_channels;
  }
  const auto hidden_layer = [&](const char* name) {
    torch::nn::Sequential layer;
    if (config_.head_channels > 0) {
      layer->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(in, config_.head_channels, 3).padding(1).bias(false)));
      layer->push_back(torch::nn::BatchNorm2d(config_.head_channels));
      layer->push_back(torch::nn::ReLU());
    }
    return register_module(name, layer);
  };
  heatmap_hidden_ = hidden_layer("heatmap_hidden");
  regression_hidden_ = hidden_layer("regression_hidden");
  const std::int64_t head_in = config_.head_channels > 0 ? config_.head_channels : in;
  heatmap_ = register_module("heatmap", torch::nn::Conv2d(torch::nn::Conv2dOptions(head_in, config_.num_classes(), 1)));
  regression_ = register_module("regression", torch::nn::Conv2d(torch::nn::Conv2dOptions(head_in, kCenterRegression, 1)));
  // Start every cell at the prior centre probability, so the focal loss does not begin with a flood of background.
  at::NoGradGuard no_grad;
  heatmap_->bias.fill_(-std::log((1.0 - config_.heatmap_prior) / config_.heatmap_prior));
}

DetectionFeatures DetectionModelImpl::forward_features(const VoxelBatch& batch) {
  const at::Tensor voxel_features = backbone_->forward(batch.tensor).features();
  const at::Tensor& input = batch.tensor.features();
  const std::int64_t frames = static_cast<std::int64_t>(batch.row_offsets.size()) - 1;
  std::vector<std::int64_t> frame_of(static_cast<std::size_t>(input.size(0)));
  for (std::int64_t b = 0; b < frames; ++b)
    for (std::int64_t r = batch.row_offsets[static_cast<std::size_t>(b)]; r < batch.row_offsets[static_cast<std::size_t>(b + 1)]; ++r)
      frame_of[static_cast<std::size_t>(r)] = b;
  const at::Tensor frame_tensor = at::from_blob(frame_of.data(), {static_cast<std::int64_t>(frame_of.size())}, at::kLong).clone().to(input.device());
  at::Tensor per_voxel = voxel_features;
  if (config_.bev_geometry) {
    // Scattered with the features in one pass (the maximum is per column): the cell maxima of (z, -z, 1) are the
    // highest z, minus the lowest z, and 1 where the cell has a voxel (0 elsewhere).
    const at::Tensor z = input.select(1, 2).detach().unsqueeze(1);
    per_voxel = at::cat({voxel_features, z, -z, at::ones_like(z)}, 1);
  }
  const at::Tensor bev = scatter_to_bev(per_voxel, input.slice(1, 0, 2), frame_tensor, frames, config_.grid);
  const at::Tensor trunk = trunk_->is_empty() ? bev : trunk_->forward(bev);
  const at::Tensor heat_in = heatmap_hidden_->is_empty() ? trunk : heatmap_hidden_->forward(trunk);
  return {heatmap_->forward(heat_in), trunk};
}

DetectionOutput DetectionModelImpl::forward(const VoxelBatch& batch) {
  const DetectionFeatures f = forward_features(batch);
  const at::Tensor regression_in = regression_hidden_->is_empty() ? f.trunk : regression_hidden_->forward(f.trunk);
  return {f.logits, regression_->forward(regression_in)};
}

at::Tensor DetectionModelImpl::regression_at(const at::Tensor& trunk, const at::Tensor& cells) const {
  if (is_training()) throw Error("detection regression_at needs eval mode (batch norm from running statistics)");
  if (!trunk.defined() || trunk.dim() != 3 || !cells.defined() || cells.dim() != 1)
    throw Error("detection regression_at needs trunk [C, rows, cols] and cells [K]");
  const std::int64_t channels = trunk.size(0), cols = trunk.size(2), k = cells.size(0);
  const at::Tensor index = cells.to(trunk.device(), at::kLong);
  const at::Tensor out_weight = regression_->weight.reshape({kCenterRegression, -1});
  if (regression_hidden_->is_empty()) {
    const at::Tensor features = trunk.reshape({channels, -1}).index_select(1, index).t();  // [K, C]
    return at::linear(features, out_weight, regression_->bias);
  }
  // The 3 x 3 neighbourhoods of the cells, zero-padded like the convolution: [K, C * 9] in the weight's order.
  const at::Tensor padded = at::constant_pad_nd(trunk, {1, 1, 1, 1}).reshape({channels, -1});
  const at::Tensor row = index.div(cols, "floor"), col = index.remainder(cols);
  std::vector<at::Tensor> taps;
  for (int dr = 0; dr < 3; ++dr)
    for (int dc = 0; dc < 3; ++dc) taps.push_back((row + dr) * (cols + 2) + (col + dc));
  const at::Tensor neighbourhood = at::stack(taps, 1).reshape({-1});                                          // [K * 9]
  const at::Tensor patches = padded.index_select(1, neighbourhood).reshape({channels, k, 9}).permute({1, 0, 2}).reshape({k, -1});
  const auto& conv = regression_hidden_->ptr(0)->as<torch::nn::Conv2dImpl>();
  const auto& bn = regression_hidden_->ptr(1)->as<torch::nn::BatchNorm2dImpl>();
  at::Tensor hidden = at::linear(patches, conv->weight.reshape({conv->weight.size(0), -1}));
  hidden = (hidden - bn->running_mean) / at::sqrt(bn->running_var + bn->options.eps()) * bn->weight + bn->bias;
  return at::linear(at::relu(hidden), out_weight, regression_->bias);
}

std::vector<at::Tensor> DetectionModelImpl::head_parameters() const {
  std::vector<at::Tensor> out = trunk_->parameters();
  for (const at::Tensor& p : heatmap_hidden_->parameters()) out.push_back(p);
  for (const at::Tensor& p : regression_hidden_->parameters()) out.push_back(p);
  for (const at::Tensor& p : heatmap_->parameters()) out.push_back(p);
  for (const at::Tensor& p : regression_->parameters()) out.push_back(p);
  return out;
}

namespace {

constexpr const char* kFormat = "psa-ssl/detection-model";
constexpr std::int64_t kVersion = 1;
constexpr const char* kWhat = "detection model";

DetectionModelConfig read_config(torch::serialize::InputArchive& archive, const std::filesystem::path& file) {
  torch::serialize::InputArchive config;
  if (!archive.try_read("config", config)) throw Error("detection model has no 'config' section", {file.string(), ""});
  DetectionModelConfig c;
  c.backbone = archive::read_backbone_config(config, file, kWhat);
  const auto value = [&](const char* key) { return archive::read_value(config, key, file, kWhat); };
  try {
    c.classes.clear();
    const std::string names = value("classes").toStringRef();
    for (std::size_t start = 0; start <= names.size();) {
      const std::size_t comma = std::min(names.find(',', start), names.size());
      c.classes.push_back(names.substr(start, comma - start));
      start = comma + 1;
    }
    c.bev_channels = static_cast<int>(value("bev_channels").toInt());
    c.bev_layers = static_cast<int>(value("bev_layers").toInt());
    c10::IValue geometry;
    c.bev_geometry = config.try_read("bev_geometry", geometry) && geometry.toInt() != 0;
    c10::IValue head_channels;
    c.head_channels = config.try_read("head_channels", head_channels) ? static_cast<int>(head_channels.toInt()) : 0;
    c.heatmap_prior = value("heatmap_prior").toDouble();
    c.grid.x_min = value("grid_x_min").toDouble();
    c.grid.x_max = value("grid_x_max").toDouble();
    c.grid.y_min = value("grid_y_min").toDouble();
    c.grid.y_max = value("grid_y_max").toDouble();
    c.grid.cell = value("grid_cell").toDouble();
  } catch (const c10::Error& e) {
    throw Error("detection model config has a value of the wrong type: " + std::string(e.what_without_backtrace()).substr(0, 200), {file.string(), ""});
  }
  try {
    c.validate();
  } catch (const UsageError& e) {
    throw Error("detection model config is invalid: " + e.message(), {file.string(), ""});
  }
  return c;
}

}  // namespace

void save_detection_model(const DetectionModelImpl& model, const std::filesystem::path& file) {
  const DetectionModelConfig& c = model.config();
  torch::serialize::OutputArchive out;
  archive::write_header(out, kFormat, kVersion);
  torch::serialize::OutputArchive config;
  archive::write_backbone_config(config, c.backbone);
  std::string names;
  for (const std::string& n : c.classes) names += (names.empty() ? "" : ",") + n;
  config.write("classes", c10::IValue(names));
  config.write("bev_channels", c10::IValue(static_cast<std::int64_t>(c.bev_channels)));
  config.write("bev_layers", c10::IValue(static_cast<std::int64_t>(c.bev_layers)));
  config.write("bev_geometry", c10::IValue(static_cast<std::int64_t>(c.bev_geometry ? 1 : 0)));
  config.write("head_channels", c10::IValue(static_cast<std::int64_t>(c.head_channels)));
  config.write("heatmap_prior", c10::IValue(c.heatmap_prior));
  config.write("grid_x_min", c10::IValue(c.grid.x_min));
  config.write("grid_x_max", c10::IValue(c.grid.x_max));
  config.write("grid_y_min", c10::IValue(c.grid.y_min));
  config.write("grid_y_max", c10::IValue(c.grid.y_max));
  config.write("grid_cell", c10::IValue(c.grid.cell));
  out.write("config", config);
  archive::write_with_model(out, model, file, kWhat);
}

DetectionModelConfig read_detection_model_config(const std::filesystem::path& file) {
  torch::serialize::InputArchive in = archive::open(file, kFormat, kVersion, kWhat);
  return read_config(in, file);
}

DetectionModel load_detection_model(const std::filesystem::path& file) {
  torch::serialize::InputArchive in = archive::open(file, kFormat, kVersion, kWhat);
  DetectionModel model(read_config(in, file));
  torch::serialize::InputArchive weights;
  if (!in.try_read("model", weights)) throw Error("detection model has no 'model' section", {file.string(), ""});
  try {
    model->load(weights);
  } catch (const c10::Error& e) {
    throw Error("stored weights do not fit the model: " + std::string(e.what_without_backtrace()).substr(0, 300), {file.string(), ""});
  }
  return model;
}

void load_pretrained_backbone(DetectionModelImpl& model, const std::filesystem::path& checkpoint) { load_checkpoint(*model.backbone(), checkpoint); }

}  // namespace psa::trainer::det
