#pragma once
// The SGD optimiser of PSA-SSL and SegContrast: momentum with Nesterov and L2 weight decay.
// Like the reference (torch.optim.SGD over model.parameters()), weight decay applies to every trainable tensor,
// BatchNorm gamma/beta included; there is no no-decay parameter group.
#include <ATen/core/Tensor.h>

#include <memory>
#include <vector>

namespace torch::optim {
class Optimizer;
class SGD;
}  // namespace torch::optim

namespace psa::trainer::train {

struct SgdParams {
  double lr = 0.12;             // initial learning rate; the schedule overrides it every step (reference pretraining: 0.12)
  double momentum = 0.9;        // reference: 0.9
  bool nesterov = true;         // reference: Nesterov on
  double weight_decay = 1e-4;   // L2 on every parameter, BN included (reference: 1e-4)

  // Throws psa::UsageError naming the field for negative or non-finite values, or Nesterov without momentum.
  void validate() const;
};

// An SGD over `parameters` (which must require gradients); throws psa::UsageError for an empty list.
std::unique_ptr<torch::optim::SGD> make_sgd(const std::vector<at::Tensor>& parameters, const SgdParams& params);

// Sets the learning rate of every parameter group.
void set_learning_rate(torch::optim::Optimizer& optimizer, double lr);

}  // namespace psa::trainer::train
