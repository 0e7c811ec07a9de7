#include "psa/trainer/seg/seg_loss.hpp"

#include <ATen/ATen.h>

#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer::seg {

namespace {

std::string shape(const at::Tensor& t) {
  std::string s = "[";
  for (std::int64_t d = 0; d < t.dim(); ++d) s += (d ? ", " : "") + std::to_string(t.size(d));
  return s + "]";
}

void check_pair(const at::Tensor& scores, const at::Tensor& labels, const char* what) {
  if (scores.dim() != 2) throw Error(std::string(what) + " must be [N, C], got " + shape(scores));
  if (labels.dim() != 1 || labels.size(0) != scores.size(0))
    throw Error("labels " + shape(labels) + " do not match " + what + " " + shape(scores));
}

}  // namespace

at::Tensor lovasz_grad(const at::Tensor& sorted_foreground) {
  const at::Tensor gts = sorted_foreground.sum();
  const at::Tensor intersection = gts - sorted_foreground.cumsum(0);
  const at::Tensor union_ = gts + (1 - sorted_foreground).cumsum(0);
  at::Tensor jaccard = 1 - intersection / union_;
  const std::int64_t p = sorted_foreground.size(0);
  if (p > 1) jaccard = at::cat({jaccard.slice(0, 0, 1), jaccard.slice(0, 1, p) - jaccard.slice(0, 0, p - 1)});
  return jaccard;
}

at::Tensor lovasz_softmax(const at::Tensor& probabilities, const at::Tensor& labels, std::int64_t ignore_index) {
  check_pair(probabilities, labels, "probabilities");
  at::Tensor probs = probabilities;
  at::Tensor y = labels;
  if (ignore_index >= 0) {
    const at::Tensor keep = labels != ignore_index;
    probs = probabilities.index({keep});
    y = labels.index({keep});
  }
  if (probs.size(0) == 0) return probabilities.sum() * 0;
  const std::int64_t classes = probs.size(1);
  // Only classes present in the labels contribute (the reference's classes='present').
  const at::Tensor present = at::bincount(y, {}, classes).cpu();
  const std::int64_t* counts = present.data_ptr<std::int64_t>();
  std::vector<at::Tensor> losses;
  for (std::int64_t c = 0; c < classes; ++c) {
    if (counts[c] == 0) continue;
    const at::Tensor foreground = (y == c).to(probs.scalar_type());
    const at::Tensor errors = (foreground - probs.select(1, c)).abs();
    const auto [sorted_errors, order] = errors.sort(0, /*descending=*/true);
    losses.push_back(at::dot(sorted_errors, lovasz_grad(foreground.index_select(0, order))));
  }
  if (losses.empty()) return probabilities.sum() * 0;
  return at::stack(losses).mean();
}

SegLoss segmentation_loss(const at::Tensor& logits, const at::Tensor& labels, const SegLossParams& params) {
  check_pair(logits, labels, "logits");
  SegLoss loss;
  const bool any_labelled = params.ignore_index < 0 || (labels != params.ignore_index).any().item<bool>();
  // torch's mean over zero points is NaN; a batch with no labelled point contributes nothing instead.
  loss.cross_entropy = any_labelled ? at::cross_entropy_loss(logits, labels, {}, at::Reduction::Mean, params.ignore_index)
                                    : logits.sum() * 0;
  loss.lovasz = lovasz_softmax(at::softmax(logits, 1), labels, params.ignore_index);
  loss.total = params.cross_entropy_weight * loss.cross_entropy + params.lovasz_weight * loss.lovasz;
  return loss;
}

}  // namespace psa::trainer::seg
