#pragma once
// The MoCo momentum (key) encoder as an exponential moving average of the query encoder.
//
// Batch-norm running statistics are NOT averaged: as in MoCo, the key encoder keeps its own running_mean /
// running_var, which it updates itself because it runs in train mode (batch statistics) like the query
// encoder. Those running statistics are never used during pretraining and are not exported (the exported
// backbone is the query one), so averaging them would change nothing that matters; copying them would tie the
// key's BN state to the query's. Only copy_module_state (the initial key = query) copies buffers.
#include <torch/nn/module.h>

namespace psa::trainer {

// key <- query for every parameter and buffer, matched by name; key parameters are set to requires_grad false.
// Throws psa::Error when the two modules' names or shapes differ (naming the first mismatch).
void copy_module_state(torch::nn::Module& key, const torch::nn::Module& query);

// key = momentum * key + (1 - momentum) * query over parameters (matched by name), without autograd. momentum
// in [0, 1] (MoCo: 0.999; 0 copies, 1 freezes); throws psa::UsageError otherwise and psa::Error for modules
// that differ.
void ema_update(torch::nn::Module& key, const torch::nn::Module& query, double momentum);

}  // namespace psa::trainer
