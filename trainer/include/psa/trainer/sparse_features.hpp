#pragma once
// Feature-wise operators on sparse tensors: they act on the [rows, C] feature matrix and keep the voxels, so
// they are ordinary (autograd-tracked) ATen ops plus the checks that both operands share their sites.
#include <ATen/core/Tensor.h>

#include <vector>

#include "psa/trainer/collectives.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer {

SparseTensor relu(const SparseTensor& x);
// Zeroes each feature with probability p while training (scaling the rest by 1 / (1 - p)); identity otherwise.
SparseTensor dropout(const SparseTensor& x, double p, bool training);

struct BatchNormState {
  at::Tensor weight;        // [C] scale (gamma), or undefined for none
  at::Tensor bias;          // [C] shift (beta), or undefined for none
  at::Tensor running_mean;  // [C] updated in training mode
  at::Tensor running_var;   // [C] updated in training mode
  bool training = true;     // batch statistics and running-stat updates (true) or running stats (false)
  double momentum = 0.1;    // running-stat update rate; torch / MinkowskiBatchNorm default
  double eps = 1e-5;        // variance floor; torch / MinkowskiBatchNorm default
  const Collectives* sync = nullptr;  // training statistics over every rank (sync_batch_norm.hpp); null = local
};
// Batch norm over all voxels of the batch (MinkowskiBatchNorm = BatchNorm1d on the feature matrix). An empty
// tensor passes through unchanged, except under synchronised statistics with several ranks, where every rank
// must take part in the collectives.
SparseTensor batch_norm(const SparseTensor& x, const BatchNormState& state);
// The same on a plain [rows, C] matrix (the heads' batch norms): torch's kernel in one process, the
// synchronised statistics with several ranks, and the one-row rule.
at::Tensor batch_norm_rows(const at::Tensor& features, const BatchNormState& state);

// Concatenates features along channels; every tensor must have the same sites (same manager and stride).
SparseTensor cat_features(const std::vector<SparseTensor>& parts);
// a + b on the same sites (residual connections).
SparseTensor add_features(const SparseTensor& a, const SparseTensor& b);

}  // namespace psa::trainer
