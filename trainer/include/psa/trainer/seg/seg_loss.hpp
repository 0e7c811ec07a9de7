#pragma once
// The PSA-SSL fine-tuning loss: cross-entropy + Lovász-softmax, both ignoring the ignore class, 1 : 1.
// Lovász-softmax (Berman et al. 2018) is the convex surrogate of the per-class Jaccard loss: per class c present
// in the labels, the errors |1[y = c] - p_c| are sorted in decreasing order and dotted with the gradient of the
// Jaccard index along that order; the loss is the mean over present classes. Device-agnostic.
#include <ATen/core/Tensor.h>

#include <cstdint>

namespace psa::trainer::seg {

// Gradient of the Lovász extension of the Jaccard loss for foreground indicators sorted by decreasing error:
// J_i = 1 - (G - cumsum_i) / (G + cumsum of background_i), then first differences. [P] float in, [P] out.
at::Tensor lovasz_grad(const at::Tensor& sorted_foreground);

// probabilities [N, C] (rows sum to 1), labels [N] int64. Points labelled `ignore_index` are left out (pass -1
// to keep all). Returns a scalar; 0 (still attached to the graph) when no point remains. Throws psa::Error for
// mismatched shapes.
at::Tensor lovasz_softmax(const at::Tensor& probabilities, const at::Tensor& labels, std::int64_t ignore_index = 0);

struct SegLossParams {
  double cross_entropy_weight = 1.0;  // CE and Lovász weighted 1 : 1, as the reference
  double lovasz_weight = 1.0;         // reference: 1
  std::int64_t ignore_index = 0;      // training id never learned nor scored (0 = unlabeled / noise / UNDEFINED)
};

struct SegLoss {
  at::Tensor total;          // weighted sum, the value to backpropagate
  at::Tensor cross_entropy;  // mean over non-ignored points (0 when there is none)
  at::Tensor lovasz;         // Lovász-softmax of the softmax of the logits
};

// logits [N, C], labels [N] int64 training ids in [0, C). Throws psa::Error for mismatched shapes.
SegLoss segmentation_loss(const at::Tensor& logits, const at::Tensor& labels, const SegLossParams& params = {});

}  // namespace psa::trainer::seg
