#pragma once
// The PSA-SSL segmentation network: the MinkUNet backbone plus one Linear(96 -> C) head per voxel, and
// its versioned file, which carries everything psa-eval needs (backbone configuration, class count, dataset).
//   format      "psa-ssl/segmodel" (string)
//   version     kSegModelVersion (int); readers reject newer versions
//   config/...  backbone in_channels, widths, blocks, bn_momentum, bn_eps; num_classes; dataset (string)
//   model       module archive: backbone/<MinkUNet paths>, head_weight [C, 96], head_bias [C]
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer::seg {

inline constexpr std::int64_t kSegModelVersion = 1;

struct SegModelConfig {
  MinkUNetConfig backbone;                // from the pretrained checkpoint, or the config when training from scratch
  int num_classes = 20;                   // C incl. the ignore class: 20 SemanticKITTI, 17 nuScenes, 23 Waymo
  std::string dataset = "semantickitti";  // learning-map name, so psa-eval maps ids and names the same way

  // Throws psa::UsageError for num_classes < 2 or an invalid backbone.
  void validate() const;
  bool operator==(const SegModelConfig&) const = default;
};

class SegModelImpl : public torch::nn::Module {
 public:
  explicit SegModelImpl(SegModelConfig config);
  // Per-voxel class logits [input.rows(), num_classes].
  at::Tensor forward(const SparseTensor& input);

  const SegModelConfig& config() const { return config_; }
  MinkUNet& backbone() { return backbone_; }
  const MinkUNet& backbone() const { return backbone_; }
  const at::Tensor& head_weight() const { return head_weight_; }
  const at::Tensor& head_bias() const { return head_bias_; }

 private:
  SegModelConfig config_;
  MinkUNet backbone_{nullptr};
  at::Tensor head_weight_, head_bias_;  // torch::nn::Linear's layout and initialisation: U(+-1/sqrt(96))
};
TORCH_MODULE(SegModel);

// Copies every backbone parameter and buffer from a MinkUNet checkpoint (checkpoint.hpp); the backbone
// configurations must agree. Throws psa::Error naming the file otherwise.
void load_pretrained_backbone(SegModelImpl& model, const std::filesystem::path& checkpoint);

// Writes the model (weights, BN statistics, config) via psa::AtomicFile.
void save_seg_model(const SegModelImpl& model, const std::filesystem::path& file);
// The configuration stored in a segmentation-model file.
SegModelConfig read_seg_model_config(const std::filesystem::path& file);
// Restores weights into `model`, whose configuration must equal the stored one.
void load_seg_model_weights(SegModelImpl& model, const std::filesystem::path& file);
// A new model built from the stored configuration with the stored weights.
SegModel load_seg_model(const std::filesystem::path& file);

}  // namespace psa::trainer::seg
