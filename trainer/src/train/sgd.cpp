#include "psa/trainer/train/sgd.hpp"

#include <torch/optim/sgd.h>

#include <cmath>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer::train {

void SgdParams::validate() const {
  const auto check = [](const char* name, double v) {
    if (!std::isfinite(v) || v < 0) throw UsageError(std::string(name) + " is " + std::to_string(v) + ", expected a finite value >= 0");
  };
  check("lr", lr);
  check("momentum", momentum);
  check("weight_decay", weight_decay);
  if (nesterov && momentum <= 0) throw UsageError("nesterov needs momentum > 0, momentum is " + std::to_string(momentum));
}

std::unique_ptr<torch::optim::SGD> make_sgd(const std::vector<at::Tensor>& parameters, const SgdParams& params) {
  params.validate();
  if (parameters.empty()) throw UsageError("the optimiser got no trainable parameters");
  torch::optim::SGDOptions options(params.lr);
  options.momentum(params.momentum).nesterov(params.nesterov).weight_decay(params.weight_decay).dampening(0);
  return std::make_unique<torch::optim::SGD>(parameters, options);
}

void set_learning_rate(torch::optim::Optimizer& optimizer, double lr) {
  for (auto& group : optimizer.param_groups()) group.options().set_lr(lr);
}

}  // namespace psa::trainer::train
