#pragma once
// Sparse convolutions: gather -> GEMM -> scatter-add over a kernel map, with autograd.
//   submanifold   stride 1, odd kernel, output on the input's voxels (any dilation);
//   strided       stride s > 1, output on the coarser set floor(c / s), taps 0 .. k-1 like a dense strided conv;
//   transposed    the inverse of a strided conv: from stride S back to the finer set S / s (which must exist).
// Each equals the dense conv3d / conv_transpose3d restricted to the active sites (tests/trainer).
#include <ATen/core/Tensor.h>

#include <memory>

#include "psa/trainer/kernel_map.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer {

struct SparseConvParams {
  int kernel_size = 3;      // taps per axis
  int stride = 1;           // 1 = submanifold; > 1 = strided, or upsampling when transposed
  int dilation = 1;         // tap spacing in voxels of the finer level
  bool transposed = false;  // true: upsample from the input's stride to stride / `stride`
};

// weight: [kernel_size^3, C_in, C_out], tap order of kernel_offsets() (the dense conv3d weight permuted to
// (kx, ky, kz, in, out)); same dtype and device as the features. No bias (MinkUNet uses none).
SparseTensor sparse_conv(const SparseTensor& input, const at::Tensor& weight, const SparseConvParams& params);

// Which way a map is walked: forward reads map inputs and writes map outputs; transposed the opposite.
enum class MapDirection { forward, transposed };

// The autograd operator under sparse_conv: [rows of the read side, C_in] -> [rows of the written side, C_out].
// Differentiable in features and weight (first order). `options` pick the compute path (backend, chunk_rows);
// their map_method is not used here.
at::Tensor apply_kernel_map(const at::Tensor& features, const at::Tensor& weight, std::shared_ptr<const KernelMap> map,
                            MapDirection direction, const EngineOptions& options = {});

// Dense conv3d weight [C_out, C_in, k, k, k] -> sparse layout [k^3, C_in, C_out]; conv_transpose3d weight
// [C_in, C_out, k, k, k] -> [k^3, C_in, C_out]. For loading dense checkpoints and for the exactness tests.
at::Tensor sparse_weight_from_conv3d(const at::Tensor& dense_weight);
at::Tensor sparse_weight_from_conv_transpose3d(const at::Tensor& dense_weight);

}  // namespace psa::trainer
