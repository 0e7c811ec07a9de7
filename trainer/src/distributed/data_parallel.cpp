#include "psa/trainer/distributed/data_parallel.hpp"

#include <ATen/ATen.h>

#include "psa/common/error.hpp"
#include "psa/trainer/distributed/module_broadcast.hpp"
#include "psa/trainer/distributed/process_group_collectives.hpp"
#include "psa/trainer/distributed/sync_batch_norm.hpp"

namespace psa::trainer {

DataParallel::DataParallel(const DistributedOptions& options, DataParallelParams params)
    : params_(params), collectives_(make_collectives(options)) {}

DataParallel::~DataParallel() = default;

void DataParallel::model_ready(torch::nn::Module& model, std::vector<at::Tensor> trainable_parameters) {
  if (params_.sync_batch_norm) enable_sync_batch_norm(model, collectives_.get());
  if (params_.broadcast_initial_weights) broadcast_module_state(model, *collectives_);
  reducer_ = std::make_unique<GradientAllReducer>(std::move(trainable_parameters), *collectives_, params_.gradients);
}

void DataParallel::before_backward() {
  if (reducer_) reducer_->prepare_for_backward();
}

void DataParallel::after_backward() {
  if (!reducer_) throw Error("DataParallel::after_backward before model_ready: no gradient reducer");
  reducer_->synchronize();
}

void DataParallel::barrier() const {
  if (const auto* pg = dynamic_cast<const ProcessGroupCollectives*>(collectives_.get())) pg->barrier();
}

}  // namespace psa::trainer
