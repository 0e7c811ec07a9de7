#pragma once
// Gradient clipping by total L2 norm, as torch.nn.utils.clip_grad_norm_ in the reference (max norm 10 in tools/main_dist.py).
#include <ATen/core/Tensor.h>

#include <vector>

namespace psa::trainer::train {

// Scales the gradients of `parameters` in place so that their joint L2 norm is at most `max_norm`, and returns the
// norm before clipping (for the log). Tensors without a gradient are skipped; max_norm <= 0 disables clipping but
// still measures. A non-finite norm leaves the gradients untouched, so the caller can report the step.
double clip_gradient_norm(const std::vector<at::Tensor>& parameters, double max_norm);

}  // namespace psa::trainer::train
