// Builds the installed MinkUNet and runs it on a few voxels.
#include <ATen/ATen.h>

#include <cstdio>

#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/sparse_tensor.hpp"

int main() {
  psa::trainer::MinkUNet net(psa::trainer::MinkUNetConfig::tiny());
  net->eval();
  const at::Tensor coordinates = at::tensor({0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 5, 5, 5}, at::kInt).view({4, 4});
  const psa::trainer::SparseTensor input(coordinates, at::ones({4, 4}));
  const auto output = net->forward(input);
  std::printf("MinkUNet tiny: %lld parameters, output %lld x %lld\n", static_cast<long long>(net->parameter_count()),
              static_cast<long long>(output.rows()), static_cast<long long>(output.channels()));
  return output.rows() == 4 ? 0 : 1;
}
