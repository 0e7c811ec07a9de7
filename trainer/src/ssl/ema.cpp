#include "psa/trainer/ssl/ema.hpp"

#include <ATen/core/grad_mode.h>

#include <cmath>
#include <string>

#include "psa/common/error.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

namespace {

// Pairs tensors of two modules by name; the order of named_parameters is the registration order, but matching
// by name turns a structural mismatch into a clear error instead of a silent cross-wiring.
template <typename Each>
void for_each_pair(const torch::OrderedDict<std::string, at::Tensor>& key, const torch::OrderedDict<std::string, at::Tensor>& query, const char* kind, Each each) {
  if (key.size() != query.size())
    throw Error(std::string("key encoder has ") + std::to_string(key.size()) + " " + kind + ", query encoder " + std::to_string(query.size()));
  for (const auto& item : key) {
    const at::Tensor* source = query.find(item.key());
    if (source == nullptr) throw Error(std::string("query encoder has no ") + kind + " named " + item.key());
    if (source->sizes() != item.value().sizes())
      throw Error(std::string(kind) + " " + item.key() + " is " + ssl_detail::shape_of(item.value()) + " in the key encoder, " + ssl_detail::shape_of(*source) + " in the query encoder");
    each(item.value(), *source);
  }
}

}  // namespace

void copy_module_state(torch::nn::Module& key, const torch::nn::Module& query) {
  at::NoGradGuard no_grad;
  for_each_pair(key.named_parameters(), query.named_parameters(), "parameters", [](at::Tensor k, const at::Tensor& q) {
    k.copy_(q);
    k.set_requires_grad(false);
  });
  for_each_pair(key.named_buffers(), query.named_buffers(), "buffers", [](at::Tensor k, const at::Tensor& q) { k.copy_(q); });
}

void ema_update(torch::nn::Module& key, const torch::nn::Module& query, double momentum) {
  if (!(momentum >= 0.0 && momentum <= 1.0)) throw UsageError("EMA momentum must lie in [0, 1], got " + std::to_string(momentum));
  at::NoGradGuard no_grad;
  for_each_pair(key.named_parameters(), query.named_parameters(), "parameters",
                [momentum](at::Tensor k, const at::Tensor& q) { k.mul_(momentum).add_(q.detach(), 1.0 - momentum); });
}

}  // namespace psa::trainer
