#pragma once
// Synchronised batch norm: the batch statistics of every BN layer are taken over the voxels of all ranks, so
// W ranks with B scenes each compute what one process computes with W*B scenes. Costs two small all-reduces
// per BN layer per forward (sum and count, then the centred sum of squares: the two-pass form keeps the
// variance as accurate as the local computation).
#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>

#include <cstddef>

#include "psa/trainer/collectives.hpp"
#include "psa/trainer/sparse_features.hpp"

namespace psa::trainer {

// Batch norm of `features` [rows, C] in training mode with statistics over all ranks; updates
// state.running_mean / running_var (unbiased variance, like torch) when defined. Differentiable (gradients
// flow through the shared statistics to every rank). Any row count, zero included: a rank without voxels
// still takes part in the collectives.
at::Tensor sync_batch_norm(const at::Tensor& features, const BatchNormState& state, const Collectives& collectives);

// Switches every SparseBatchNorm in `module` to synchronised statistics over `collectives` (nullptr switches
// back to local statistics). `collectives` must outlive the module's use. Returns the number of layers set.
// With world size 1 the layers keep using torch's batch norm, so single-process numbers do not change.
std::size_t enable_sync_batch_norm(torch::nn::Module& module, const Collectives* collectives);

}  // namespace psa::trainer
