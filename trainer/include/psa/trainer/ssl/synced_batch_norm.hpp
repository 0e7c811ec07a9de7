#pragma once
// BatchNorm1d whose training statistics cover the rows of every rank (SyncBN, as the PSA box head uses): a module
// holding the parameters and running statistics around sync_batch_norm (distributed/sync_batch_norm.hpp), the same
// statistics code the backbone's synchronised batch norm uses. With one rank this is torch::nn::BatchNorm1d in train
// mode (same output, gradients and running statistics); a batch of one row leaves the running statistics alone.
#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include "psa/trainer/collectives.hpp"

namespace psa::trainer {

class SyncedBatchNorm1dImpl : public torch::nn::Module {
 public:
  // momentum and eps as torch::nn::BatchNorm1d (defaults 0.1 and 1e-5; the PCDet head keeps them).
  explicit SyncedBatchNorm1dImpl(int channels, double momentum = 0.1, double eps = 1e-5);

  // x [N, C]. Training: global batch statistics and a running-statistics update (unbiased variance, as torch).
  // Every rank must call this the same number of times, also with N = 0 (it still joins the reduction).
  // Global N = 0 returns x unchanged; global N = 1 gives beta (the row equals the mean) and leaves the running
  // statistics alone, because the unbiased variance of one row is undefined (torch's BatchNorm1d refuses it).
  // Eval: the running statistics, no communication.
  at::Tensor forward(const at::Tensor& x, const Collectives& collectives);

  const at::Tensor& weight() const { return weight_; }
  const at::Tensor& bias() const { return bias_; }
  const at::Tensor& running_mean() const { return running_mean_; }
  const at::Tensor& running_var() const { return running_var_; }

 private:
  int channels_;
  double momentum_, eps_;
  at::Tensor weight_, bias_, running_mean_, running_var_, num_batches_tracked_;
};
TORCH_MODULE(SyncedBatchNorm1d);

}  // namespace psa::trainer
