#include "psa/trainer/ssl/losses.hpp"

#include <ATen/ops/abs.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/log_softmax.h>
#include <ATen/ops/where.h>
#include <ATen/ops/zeros.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "psa/common/error.hpp"
#include "psa/trainer/ssl/box_coder.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

namespace {

// Norm floor: a zero row (a pooled segment without voxels) stays zero instead of becoming NaN.
constexpr double kNormFloor = 1e-12;

at::Tensor l2_normalise(const at::Tensor& x) { return x / x.norm(2, {1}, /*keepdim=*/true).clamp_min(kNormFloor); }

}  // namespace

at::Tensor smooth_l1(const at::Tensor& pred, const at::Tensor& target, double beta) {
  if (!(beta >= 0.0) || !std::isfinite(beta)) throw UsageError("smooth L1 beta must be >= 0 and finite, got " + std::to_string(beta));
  if (!pred.defined() || !target.defined() || pred.sizes() != target.sizes())
    throw Error("smooth L1 needs equal shapes, got prediction " + ssl_detail::shape_of(pred) + " and target " + ssl_detail::shape_of(target));
  const at::Tensor d = (pred - target.to(pred.options())).abs();
  if (beta == 0.0) return d;
  return at::where(d < beta, 0.5 * d * d / beta, d - 0.5 * beta);
}

at::Tensor box_regression_loss(const at::Tensor& pred, const at::Tensor& target, double normaliser, double beta) {
  ssl_detail::require_matrix(pred, kBoxCodeSize, "box prediction");
  ssl_detail::require_matrix(target, kBoxCodeSize, "box target");
  ssl_detail::require_same_rows(pred, "box prediction", target, "box target");
  if (!std::isfinite(normaliser)) throw Error("box regression normaliser is not finite");
  return smooth_l1(pred, target, beta).sum() / std::max(normaliser, 1.0);
}

InfoNceResult info_nce(const at::Tensor& q, const at::Tensor& k, const at::Tensor& queue, double temperature) {
  if (!(temperature > 0.0) || !std::isfinite(temperature)) throw UsageError("InfoNCE temperature must be positive, got " + std::to_string(temperature));
  ssl_detail::require_matrix(q, -1, "InfoNCE queries");
  ssl_detail::require_matrix(k, q.size(1), "InfoNCE keys");
  ssl_detail::require_same_rows(q, "InfoNCE queries", k, "keys");
  if (queue.defined() && queue.numel() > 0) ssl_detail::require_matrix(queue, q.size(1), "InfoNCE queue");

  InfoNceResult result;
  result.count = q.size(0);
  if (result.count == 0) {
    result.loss_sum = q.sum() * 0.0;
    result.correct = at::zeros({}, q.options().requires_grad(false));
    result.positive_cosine_sum = result.correct.clone();
    result.negative_cosine_sum = result.correct.clone();
    return result;
  }
  const at::Tensor qn = l2_normalise(q);
  const at::Tensor kn = l2_normalise(k.detach().to(q.options()));
  const at::Tensor positive = (qn * kn).sum(1, /*keepdim=*/true);
  at::Tensor logits = positive;
  result.negative_cosine_sum = at::zeros({}, q.options().requires_grad(false));
  if (queue.defined() && queue.numel() > 0) {
    const at::Tensor negatives = qn.matmul(queue.detach().to(q.options()).t());
    logits = at::cat({positive, negatives}, 1);
    result.negative_cosine_sum = negatives.detach().mean(1).sum();
  }
  result.positive_cosine_sum = positive.detach().sum();
  logits = logits / temperature;
  result.loss_sum = -at::log_softmax(logits, 1).select(1, 0).sum();
  const at::Tensor detached = logits.detach();
  // A hit is a row whose arg-max is the positive; argmax breaks ties towards the lowest index, i.e. the positive.
  const at::Tensor best_negative = detached.size(1) > 1 ? std::get<0>(detached.slice(1, 1).max(1)) : detached.select(1, 0) - 1.0;
  result.correct = (detached.select(1, 0) >= best_negative).sum().to(q.scalar_type());
  return result;
}

}  // namespace psa::trainer
