#pragma once
// MinkUNet (SPVNAS-style, as pretrained by PSA-SSL and SegContrast): a stem of two 3^3 convs,
// four down stages (2^3 stride-2 conv + residual blocks), four up stages (2^3 transposed conv, concatenated
// skip, residual blocks) and one feature vector per input voxel. No convolution has a bias.
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "psa/trainer/layers.hpp"

namespace psa::trainer {

struct MinkUNetConfig {
  int in_channels = 4;                                         // x, y, z, intensity per voxel (raw coordinates as features)
  std::vector<int> widths = {32, 32, 64, 128, 256, 256, 128, 96, 96};  // stem, down 1-4, up 1-4 (the reference's cs)
  std::vector<int> blocks = {2, 2, 2, 2, 2, 2, 2, 2};          // residual blocks per down 1-4 and up 1-4 stage
  double bn_momentum = 0.1;                                    // BatchNorm1d default, as MinkowskiBatchNorm
  double bn_eps = 1e-5;                                        // BatchNorm1d default

  // The network of the paper: 21.72 M parameters for 4 input channels.
  static MinkUNetConfig reference(int in_channels = 4);
  // One residual block per stage (MinkUNet14-style depth) at the reference widths.
  static MinkUNetConfig minkunet14(int in_channels = 4);
  // A small variant for tests: narrow widths, one block per stage.
  static MinkUNetConfig tiny(int in_channels = 4);
  // Sized for experiments on a few CPU cores: minkunet14's depth at half its widths (48 output features);
  // about a quarter of its convolution FLOPs (docs/sparse-engine.md has the measured step times).
  static MinkUNetConfig cpu(int in_channels = 4);

  // Throws psa::UsageError naming the field when sizes or values are invalid.
  void validate() const;
  bool operator==(const MinkUNetConfig&) const = default;
  std::string describe() const;  // "in 4, widths [32, ...], blocks [2, ...]"
};

// The named variants (minkunet_variant_names(): reference, minkunet14, cpu, tiny) with `in_channels` inputs;
// psa::UsageError listing the names for any other.
MinkUNetConfig minkunet_variant(const std::string& name, int in_channels = 4);
std::vector<std::string> minkunet_variant_names();

class MinkUNetImpl : public torch::nn::Module {
 public:
  explicit MinkUNetImpl(MinkUNetConfig config = {});
  // `input` at any tensor stride s; the output lies on the input's voxels with widths.back() channels. The
  // network builds the strides 2s .. 16s in the input's coordinate manager.
  SparseTensor forward(const SparseTensor& input);

  const MinkUNetConfig& config() const { return config_; }
  std::int64_t output_channels() const { return config_.widths.back(); }
  // Trainable parameters (conv weights, BN gamma/beta), not running statistics.
  std::int64_t parameter_count() const;

 private:
  MinkUNetConfig config_;
  std::shared_ptr<ConvBnImpl> stem1_, stem2_;
  std::vector<std::shared_ptr<ConvBnImpl>> down_, up_;
  std::vector<std::vector<std::shared_ptr<ResidualBlockImpl>>> down_blocks_, up_blocks_;
};
TORCH_MODULE(MinkUNet);

}  // namespace psa::trainer
