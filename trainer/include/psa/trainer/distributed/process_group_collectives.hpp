#pragma once
// Collectives over a c10d process group (Gloo for CPU tensors; NCCL when the libtorch was built with it).
// Every rank must call the same collectives in the same order with tensors of matching shapes: Gloo pairs
// operations by sequence number, so a rank that skips one (an empty batch, an early return) hangs the job
// until the timeout. c10d stays out of this header (it costs seconds per TU).
#include <ATen/core/Tensor.h>

#include <memory>
#include <vector>

#include "psa/trainer/collectives.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"

namespace psa::trainer {

// An operation in flight; wait() blocks until its output tensors hold the result (and rethrows its error).
class PendingCollective {
 public:
  PendingCollective();
  ~PendingCollective();
  PendingCollective(PendingCollective&&) noexcept;
  PendingCollective& operator=(PendingCollective&&) noexcept;
  void wait();
  bool valid() const;

  struct State;
  explicit PendingCollective(std::unique_ptr<State> state);

 private:
  std::unique_ptr<State> state_;
};

class ProcessGroupCollectives : public Collectives {
 public:
  // Rendezvous with the other ranks (blocks until all world_size ranks arrive, or throws psa::Error after the
  // timeout). `options` must be resolved (resolve_distributed_options). World size 1 also works (a
  // one-member group), which the tests use to exercise the same code path.
  explicit ProcessGroupCollectives(const DistributedOptions& options);
  ~ProcessGroupCollectives() override;
  ProcessGroupCollectives(const ProcessGroupCollectives&) = delete;
  ProcessGroupCollectives& operator=(const ProcessGroupCollectives&) = delete;

  int world_size() const override;
  int rank() const override;
  // Gathers the row counts first, pads every contribution to the largest, gathers, and drops the padding.
  at::Tensor all_gather_rows(const at::Tensor& t) const override;
  at::Tensor all_reduce_sum(const at::Tensor& t) const override;
  at::Tensor all_reduce_sum_differentiable(const at::Tensor& t) const override;

  // In place, asynchronous: `t` (contiguous) holds the sum over ranks once the returned operation is waited on.
  PendingCollective all_reduce_sum_async(at::Tensor& t) const;
  // In place: every rank's `t` becomes root's.
  void broadcast(at::Tensor& t, int root = 0) const;
  void barrier() const;

  const DistributedOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The collectives a training process should use: the identity for world size 1 (no rendezvous, no threads),
// a ProcessGroupCollectives otherwise. Throws psa::UsageError for --backend nccl in a build without NCCL.
std::unique_ptr<Collectives> make_collectives(const DistributedOptions& resolved);

// True when this libtorch can run the NCCL backend.
bool nccl_available();

}  // namespace psa::trainer
