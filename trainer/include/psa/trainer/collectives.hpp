#pragma once
// The collective operations the training code needs from a data-parallel runtime. The base class is the
// single-process identity, so models and losses call these unconditionally; the c10d implementation
// (distributed/) overrides them. Losses use them to normalise by global counts, the MoCo queue to enqueue the
// keys of every rank, and synchronised batch norm to share statistics.
#include <ATen/core/Tensor.h>

namespace psa::trainer {

class Collectives {
 public:
  virtual ~Collectives() = default;
  virtual int world_size() const { return 1; }
  virtual int rank() const { return 0; }
  // Rows of `t` from every rank concatenated in rank order; ranks may contribute different row counts (the
  // trailing dimensions must agree). No gradient.
  virtual at::Tensor all_gather_rows(const at::Tensor& t) const { return t; }
  // Element-wise sum over ranks; no gradient.
  virtual at::Tensor all_reduce_sum(const at::Tensor& t) const { return t; }
  // Element-wise sum over ranks whose backward also sums the incoming gradients over ranks (for synchronised
  // batch-norm statistics).
  virtual at::Tensor all_reduce_sum_differentiable(const at::Tensor& t) const { return t; }
};

// The identity instance, for single-process runs and tests.
const Collectives& local_collectives();

}  // namespace psa::trainer
