#pragma once
// Data-parallel gradient synchronisation: after backward, every parameter's gradient is the mean (or sum)
// over ranks. Gradients are packed into flat buckets (bucket_megabytes each, parameters in reverse
// registration order, which is roughly the order backward produces them); with overlap on, a hook on each
// parameter copies its gradient into the bucket as soon as autograd computes it and launches the bucket's
// asynchronous all-reduce once it is full, so communication runs while backward continues. Buckets launch in
// index order on every rank (a full bucket waits for its predecessors), which keeps the Gloo sequence
// numbers aligned across ranks whatever order the hooks fire in. Any Collectives works: asynchronous launches
// need a ProcessGroupCollectives, others reduce synchronously in synchronize().
//
// Per step:   reducer.prepare_for_backward();  loss.backward();  reducer.synchronize();  optimizer.step();
// synchronize() also handles parameters that got no gradient this step (zeros are reduced for them, the same on
// every rank) and writes the result into param.grad(), replacing what backward accumulated there, so call
// zero_grad() every step (gradient accumulation over micro-batches is not supported). Parameters whose
// requires_grad was switched off after construction (a frozen warm-up) take part in the reduction but get no
// gradient written.
#include <ATen/core/Tensor.h>

#include <cstddef>
#include <memory>
#include <vector>

#include "psa/trainer/collectives.hpp"

namespace psa::trainer {

enum class GradientReduction {
  mean,  // divide the sum by world_size: for losses that are per-rank means (DDP's convention)
  sum,   // plain sum: for losses already normalised by a global count (all_reduce_sum of the counts)
};

struct GradientAllReducerParams {
  double bucket_megabytes = 25;                         // flat bucket size, MB (torch DDP's default bucket_cap_mb)
  bool overlap_with_backward = true;                    // launch buckets from gradient hooks during backward
  GradientReduction reduction = GradientReduction::mean;  // DDP averages
};

class GradientAllReducer {
 public:
  // `parameters` in registration order (Module::parameters()); those without requires_grad are skipped.
  // World size 1 makes every call a no-op. Parameters must be dense, of one device, and the same list (same
  // shapes, same order) on every rank; the bucket layout is checked against rank 0's once, here (a
  // collective: every rank must construct its reducer at the same point).
  GradientAllReducer(std::vector<at::Tensor> parameters, const Collectives& collectives, GradientAllReducerParams params = {});
  ~GradientAllReducer();
  GradientAllReducer(const GradientAllReducer&) = delete;
  GradientAllReducer& operator=(const GradientAllReducer&) = delete;

  // Arms the hooks for one backward pass.
  void prepare_for_backward();
  // Launches what is not launched yet, waits for every bucket and writes the reduced gradients into .grad().
  void synchronize();

  std::size_t bucket_count() const;
  // Indices into the constructor's list, counting only parameters that require grad, of each bucket in launch order.
  std::vector<std::vector<std::size_t>> bucket_layout() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace psa::trainer
