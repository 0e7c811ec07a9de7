#include "psa/trainer/ssl/embedding_spread.hpp"

#include <ATen/core/grad_mode.h>
#include <ATen/ops/isfinite.h>
#include <ATen/ops/linalg_svdvals.h>

#include <cmath>
#include <string>

#include "psa/common/error.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

EmbeddingSpread embedding_spread(const at::Tensor& rows) {
  ssl_detail::require_matrix(rows, -1, "embedding spread rows");
  at::NoGradGuard no_grad;
  EmbeddingSpread out;
  out.rows = rows.size(0);
  if (out.rows < 2 || rows.size(1) == 0) return out;
  const at::Tensor x = rows.detach().to(at::kDouble);
  if (!at::isfinite(x).all().item<bool>()) throw Error("embedding spread rows hold a non-finite value");
  const at::Tensor unit = x / x.norm(2, {1}, /*keepdim=*/true).clamp_min(1e-12);
  // Sum over ordered pairs i != j of u_i . u_j = |sum u|^2 - sum |u_i|^2, without the N x N matrix.
  const double total = unit.sum(0).pow(2).sum().item<double>();
  const double self = unit.pow(2).sum().item<double>();
  const double n = static_cast<double>(out.rows);
  out.mean_cosine = (total - self) / (n * (n - 1.0));
  // Centred: the spectrum of the covariance, the usual measure of dimensional collapse; a shared common direction
  // shows in mean_cosine instead.
  const at::Tensor sigma = at::linalg_svdvals(unit - unit.mean(0, /*keepdim=*/true));
  const double sum = sigma.sum().item<double>();
  if (!(sum > 0)) {
    out.effective_rank = 1.0;  // every row the same direction
    return out;
  }
  const at::Tensor p = sigma / sum;
  const at::Tensor kept = p.masked_select(p.gt(0));
  out.effective_rank = std::exp(-(kept * kept.log()).sum().item<double>());
  return out;
}

}  // namespace psa::trainer
