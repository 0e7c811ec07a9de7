#pragma once
// Everything a training loop needs for data parallelism, behind three call points (docs/distributed.md):
//
//   DataParallel dp(resolve_distributed_options(cli_options), {.sync_batch_norm = true});
//   ... build the model (and restore a checkpoint) ...
//   dp.model_ready(*model, model->trainable_parameters());   // sync BN on, rank 0's weights everywhere, reducer
//   per step: dp.before_backward(); loss.backward(); dp.after_backward(); optimizer.step();
//
// With world size 1 the collectives are the identity and every call is (nearly) free, so a loop can use it
// unconditionally. psa-train's PretrainHooks map one to one onto model_ready / before_backward / after_backward.
#include <torch/nn/module.h>

#include <memory>
#include <vector>

#include "psa/trainer/collectives.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"
#include "psa/trainer/distributed/gradient_all_reducer.hpp"

namespace psa::trainer {

struct DataParallelParams {
  bool sync_batch_norm = true;          // BN statistics over every rank's voxels (needed for 1-process-equal results)
  bool broadcast_initial_weights = true;  // copy rank 0's weights and buffers to every rank in model_ready
  GradientAllReducerParams gradients;   // bucket size, overlap, mean or sum
};

class DataParallel {
 public:
  // Rendezvous happens here (blocks until every rank has arrived). `options` must be resolved.
  explicit DataParallel(const DistributedOptions& options, DataParallelParams params = {});
  ~DataParallel();

  const Collectives& collectives() const { return *collectives_; }
  int rank() const { return collectives_->rank(); }
  int world_size() const { return collectives_->world_size(); }
  bool is_writer() const { return rank() == 0; }  // the rank that writes checkpoints and logs

  // Call once per model, after building it and restoring any checkpoint, before the first step (a collective).
  void model_ready(torch::nn::Module& model, std::vector<at::Tensor> trainable_parameters);
  void before_backward();
  // Gradients are reduced over ranks when this returns; then clip and step.
  void after_backward();
  // A collective for "every rank got here" (e.g. after rank 0 wrote a checkpoint the others will read).
  void barrier() const;

 private:
  DataParallelParams params_;
  std::unique_ptr<Collectives> collectives_;
  std::unique_ptr<GradientAllReducer> reducer_;
};

}  // namespace psa::trainer
