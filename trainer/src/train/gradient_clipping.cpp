#include "psa/trainer/train/gradient_clipping.hpp"

#include <ATen/ops/zeros.h>

#include <cmath>

namespace psa::trainer::train {

double clip_gradient_norm(const std::vector<at::Tensor>& parameters, double max_norm) {
  std::vector<at::Tensor> grads;
  for (const auto& p : parameters)
    if (p.grad().defined()) grads.push_back(p.grad());
  if (grads.empty()) return 0.0;
  // Sum of squares in double on the gradients' device, so the only host sync is the final scalar.
  at::Tensor squares = at::zeros({}, grads.front().options().dtype(at::kDouble));
  for (const auto& g : grads) squares += g.detach().to(at::kDouble).pow(2).sum();
  const double norm = std::sqrt(squares.item<double>());
  if (!std::isfinite(norm) || max_norm <= 0) return norm;
  // Same coefficient as torch.nn.utils.clip_grad_norm_ (1e-6 guards a zero norm).
  const double coefficient = max_norm / (norm + 1e-6);
  if (coefficient < 1.0)
    for (auto& g : grads) g.mul_(coefficient);
  return norm;
}

}  // namespace psa::trainer::train
