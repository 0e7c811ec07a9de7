#pragma once
// The pretraining losses as local sums plus counts, so the model can normalise by counts summed over ranks
// (a rank's mean is not the global mean when ranks hold different numbers of segments or foreground voxels).
#include <ATen/core/Tensor.h>

#include <cstdint>

namespace psa::trainer {

// Element-wise smooth L1 (Huber / beta): 0.5 d^2 / beta where |d| < beta, |d| - 0.5 beta elsewhere; beta = 0 is
// plain L1. pred and target must have the same shape; throws psa::Error naming both shapes, psa::UsageError for
// a negative or non-finite beta.
at::Tensor smooth_l1(const at::Tensor& pred, const at::Tensor& target, double beta);

// PCDet's point box loss: sum of smooth_l1 over rows and the 8 codes, divided by max(normaliser, 1) (the
// foreground count; a batch without foreground gives 0, not NaN). pred, target [N, 8].
at::Tensor box_regression_loss(const at::Tensor& pred, const at::Tensor& target, double normaliser, double beta = 1.0 / 9.0);

struct InfoNceResult {
  at::Tensor loss_sum;          // scalar: sum over the M rows of -log softmax(logits)[0]; connected to q's graph
  std::int64_t count = 0;       // M, the rows summed
  at::Tensor correct;           // scalar (float, no grad): rows whose positive logit is the arg-max (top-1 hits);
                                // a tensor so a GPU step needs no extra host sync
  at::Tensor positive_cosine_sum;  // scalar (no grad): sum over rows of cos(q, k+), the positive similarity
  at::Tensor negative_cosine_sum;  // scalar (no grad): sum over rows of the mean cos(q, queue row); 0 without a queue
};

// MoCo InfoNCE. q and k [M, D] are L2-normalised here (rows of zeros stay zero); queue [K, D] is used as given,
// so it must already hold unit rows (MoCoQueue does). logits = [q.k+, q.queue^T] / temperature, cross-entropy
// with target 0. k and queue get no gradient. M = 0 gives a zero loss that is still connected to q (so every
// rank runs the same backward). Throws psa::Error for mismatched shapes, psa::UsageError for temperature <= 0.
InfoNceResult info_nce(const at::Tensor& q, const at::Tensor& k, const at::Tensor& queue, double temperature);

}  // namespace psa::trainer
