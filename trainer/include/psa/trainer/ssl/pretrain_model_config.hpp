#pragma once
// Everything that defines a pretraining model: backbone, heads, losses and MoCo settings, with named presets
// for the methods of the paper. Every field is a plain value so the training tool can
// bind it to YAML keys and --set overrides.
#include <cstdint>
#include <string>
#include <vector>

#include "psa/trainer/minkunet.hpp"

namespace psa::trainer {

enum class ContrastPooling {
  cluster,  // one embedding per segment (cluster common to both views): SegContrast, PSA-SC
  scene,    // one embedding per scene: DepthContrast, PSA-DC
};
ContrastPooling parse_contrast_pooling(const std::string& name);  // "cluster" / "scene"; psa::UsageError otherwise
std::string to_string(ContrastPooling pooling);

struct PretrainModelConfig {
  std::string method = "psa_sc";                    // preset name it came from; for logs and checkpoints
  ContrastPooling pooling = ContrastPooling::cluster;  // cluster (SC) or scene (DC) max pooling before the projection
  double temperature = 0.04;                        // InfoNCE tau: 0.04 SC / 0.1 DC (PSA-SSL configs)
  std::int64_t queue_size = 65536;                  // MoCo K: 65536 SC / 8152 DC (PSA-SSL configs)
  std::uint64_t queue_seed = 0;                     // seed of the queue's initial random unit keys
  int embedding = 128;                              // projection output size (reference: 128)
  int projection_hidden = 128;                      // projection hidden width (mlp_dim [96, 128, 128])
  double dropout = 0.4;                             // dropout on voxel features before pooling (MinkowskiDropout)
  double moco_momentum = 0.999;                     // key = m key + (1 - m) query after every step (reference: 0.999)
  double contrastive_weight = 1.0;                  // weight of InfoNCE in the total loss (paper: beta1 = 1)
  bool box_regression = true;                       // PSA box-regression head on foreground voxels of both views
  double box_weight = 0.5;                          // point_box_weight (paper: beta2 = 0.5)
  double smooth_l1_beta = 1.0 / 9.0;                // smooth-L1 beta of the box and delta losses (PCDet WeightedSmoothL1)
  int box_head_hidden = 256;                        // REG_FC [256, 256]
  // true: the box head runs on the foreground voxels only (the only rows its loss reads), so its batch-norm
  // statistics are over them; a third of the voxels on our data, and a third of the head's cost. false: every
  // voxel of both views, as the reference code's point head (statistics over all voxels).
  bool box_head_foreground_only = true;
  double anchor_size = 1.0;                         // edge of the cubic anchor in metres (mean_size [[1, 1, 1]])
  // false (reference): the key view's features come from the no-grad key encoder, so its half of
  // the box loss trains only the head. true: the key view also runs through the query backbone (one more
  // backbone pass) and its box loss trains the backbone too; the contrastive keys still come from the key encoder.
  bool key_view_regression_grad = false;
  bool delta_heads = false;                         // sc-delta baseline heads
  double delta_weight = 0.5;                        // weight of the delta loss (reference: 0.5)
  int delta_hidden = 256;                           // delta MLP hidden width (reference: MLPs [256, 256])
  MinkUNetConfig backbone = MinkUNetConfig::reference(4);  // the trunk: the paper's 21.7 M-parameter MinkUNet

  // Presets: sc = SegContrast as PSA runs it, psa_sc = sc + box regression, dc =
  // DepthContrast (scene pooling, tau 0.1, K 8152), psa_dc = dc + box regression, sc_delta = sc + delta heads.
  static PretrainModelConfig sc();
  static PretrainModelConfig psa_sc();
  static PretrainModelConfig dc();
  static PretrainModelConfig psa_dc();
  static PretrainModelConfig sc_delta();
  // The preset called `name`; psa::UsageError listing preset_names() otherwise.
  static PretrainModelConfig preset(const std::string& name);
  static std::vector<std::string> preset_names();

  // psa::UsageError naming the first bad field (and the backbone's own checks).
  void validate() const;
  std::string describe() const;  // one line for logs
};

}  // namespace psa::trainer
