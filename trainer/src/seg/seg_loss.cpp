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
  // Column-wise along dim 0, so one call serves every class of a [points, classes] matrix.
  const at::Tensor gts = sorted_foreground.sum(0, /*keepdim=*/true);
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
  // Only classes present in the labels contribute (the reference's classes='present'). All of them go through
  // one [points, present classes] sort and cumsum, which torch runs on every thread, instead of a serial
  // per-class loop (about 100 ms per fine-tuning step of 66 k voxels and 20 classes).
  const at::Tensor present = at::nonzero(at::bincount(y, {}, classes).gt(0)).squeeze(1);
  if (present.size(0) == 0) return probabilities.sum() * 0;
  const at::Tensor foreground = at::one_hot(y, classes).index_select(1, present).to(probs.scalar_type());
  const at::Tensor errors = (foreground - probs.index_select(1, present)).abs();
  const auto [sorted_errors, order] = errors.sort(0, /*descending=*/true);
  return (sorted_errors * lovasz_grad(foreground.gather(0, order))).sum(0).mean();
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
