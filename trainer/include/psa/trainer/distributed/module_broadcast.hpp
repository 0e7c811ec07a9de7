#pragma once
// Start-of-training weight synchronisation for data parallelism.
#include <torch/nn/module.h>

#include "psa/trainer/collectives.hpp"

namespace psa::trainer {

// Copies rank `root`'s parameters and buffers (BN running statistics) into every rank's module, so all ranks
// start from the same weights whatever their seeds. Implemented as a sum in which only root contributes
// non-zeros, so any Collectives works and the copy is exact. A collective (every rank calls it, with modules
// of the same structure); a no-op for world size 1. Returns the number of tensors synchronised.
std::size_t broadcast_module_state(torch::nn::Module& module, const Collectives& collectives, int root = 0);

}  // namespace psa::trainer
