#include "psa/trainer/distributed/module_broadcast.hpp"

#include <ATen/ATen.h>

#include <map>
#include <vector>

namespace psa::trainer {

std::size_t broadcast_module_state(torch::nn::Module& module, const Collectives& collectives, int root) {
  if (collectives.world_size() <= 1) return 0;
  std::vector<at::Tensor> tensors;
  for (const at::Tensor& p : module.parameters(/*recurse=*/true)) tensors.push_back(p);
  for (const at::Tensor& b : module.buffers(/*recurse=*/true)) tensors.push_back(b);
  // One flat all-reduce per dtype and device (registration order inside each), instead of one per tensor.
  std::map<std::pair<int, std::string>, std::vector<std::size_t>> groups;
  std::vector<std::pair<int, std::string>> order;
  for (std::size_t i = 0; i < tensors.size(); ++i) {
    const auto key = std::make_pair(static_cast<int>(tensors[i].scalar_type()), tensors[i].device().str());
    if (!groups.count(key)) order.push_back(key);
    groups[key].push_back(i);
  }
  at::NoGradGuard no_grad;
  const bool is_root = collectives.rank() == root;
  for (const auto& key : order) {
    std::vector<at::Tensor> flat;
    for (std::size_t i : groups[key]) flat.push_back(tensors[i].detach().reshape({-1}));
    at::Tensor packed = at::cat(flat, 0);
    if (!is_root) packed.zero_();
    const at::Tensor summed = collectives.all_reduce_sum(packed);
    std::int64_t offset = 0;
    for (std::size_t i : groups[key]) {
      const std::int64_t n = tensors[i].numel();
      tensors[i].detach().copy_(summed.narrow(0, offset, n).view(tensors[i].sizes()));
      offset += n;
    }
  }
  return tensors.size();
}

}  // namespace psa::trainer
