#pragma once
// y = x W^T + b, the op of torch::nn::Linear, on our AVX-512 row kernels where the CPU has them: the heads run
// it on every foreground voxel of a batch (49 k x 256 per step), where OpenBLAS's Haswell kernels, the only
// ones this machine kind may use, reach half the speed. Row tasks for y and grad x; the weight gradient sums a
// fixed number of row blocks in a fixed order, so the result does not depend on the thread count. Other
// devices, dtypes and CPUs use at::linear.
#include <ATen/core/Tensor.h>

namespace psa::trainer {

// x [rows, in], weight [out, in], bias [out] or undefined. Differentiable in all three.
at::Tensor row_linear(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias);

}  // namespace psa::trainer
