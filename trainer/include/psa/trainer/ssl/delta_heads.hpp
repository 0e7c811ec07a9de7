#pragma once
// The "SC + delta scale / rotation" baseline heads (PSA pretext_heads/reg_heads.py): from the
// concatenated query and key embeddings of a segment, one MLP predicts (cos, sin) of heading_q - heading_k and
// one the length ratio l_q / l_k. Each MLP is Linear(2E -> 256), ReLU, Linear(256 -> 256), ReLU,
// Linear(256 -> out): "[256, 256]" read as two hidden layers like the box head's REG_FC; no batch norm, because a
// batch holds few segments (down to one).
#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <memory>

namespace torch::nn {
class LinearImpl;
}

namespace psa::trainer {

inline constexpr int kDeltaCodeSize = 3;  // cos(dh), sin(dh), l_q / l_k

struct DeltaHeadsConfig {
  int embedding = 128;  // per view; the heads see 2 x embedding (reference: 128 + 128)
  int hidden = 256;     // both hidden layers of each MLP (reference: MLPs [256, 256])

  void validate() const;  // psa::UsageError naming the field
};

class DeltaHeadsImpl : public torch::nn::Module {
 public:
  explicit DeltaHeadsImpl(DeltaHeadsConfig config = {});
  // query, key [M, embedding] -> [M, 3] = (cos dh, sin dh, l_q / l_k) predictions.
  at::Tensor forward(const at::Tensor& query, const at::Tensor& key);
  const DeltaHeadsConfig& config() const { return config_; }

 private:
  DeltaHeadsConfig config_;
  std::shared_ptr<torch::nn::LinearImpl> rotation1_, rotation2_, rotation_out_, scale1_, scale2_, scale_out_;
};
TORCH_MODULE(DeltaHeads);

// Targets from the per-segment boxes of both views (PretrainView::segment_box as [M, 7]): [M, 3] =
// (cos(h_q - h_k), sin(h_q - h_k), l_q / max(l_k, 1e-5)).
at::Tensor delta_targets(const at::Tensor& query_boxes, const at::Tensor& key_boxes);

}  // namespace psa::trainer
