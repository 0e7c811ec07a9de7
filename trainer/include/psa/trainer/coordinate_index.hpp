#pragma once
// Row lookup over one coordinate set: the structure every kernel map reading from that set searches. The
// coordinate manager builds one per stride level and shares it. Two methods behind one seam:
//   cpu_hash       open-addressing hash on raw pointers (CPU tensors only);
//   sorted_search  sorted 64-bit keys + searchsorted, pure tensor ops, so it runs unchanged on CUDA.
#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>

#include "psa/trainer/coordinate_hash.hpp"
#include "psa/trainer/coordinate_key.hpp"

namespace psa::trainer {

enum class KernelMapMethod {
  automatic,      // cpu_hash for CPU coordinates, sorted_search on any other device
  cpu_hash,       // CoordinateHash; faster on CPU (see docs/sparse-engine.md)
  sorted_search,  // tensor ops on the coordinates' device
};

// `automatic` resolved for coordinates on `device`; cpu_hash on a non-CPU device throws psa::UsageError.
KernelMapMethod resolve_kernel_map_method(KernelMapMethod method, const c10::Device& device);

struct CoordinateIndex {
  KernelMapMethod method = KernelMapMethod::sorted_search;  // resolved method (never automatic)
  KeyPacking packing;                                       // sized from this set's bounds
  std::int64_t rows = 0;                                    // coordinate rows in the set
  std::shared_ptr<const CoordinateHash> hash;               // cpu_hash: key -> row
  at::Tensor sorted_keys;                                   // sorted_search: [rows] int64, ascending
  at::Tensor sorted_rows;                                   // sorted_search: [rows] int64, the row of each sorted key
};

// Checks that `coordinates` is an [N, 4] int32 tensor and builds the lookup. Duplicate rows throw psa::Error
// naming the coordinate and both row numbers.
CoordinateIndex build_coordinate_index(const at::Tensor& coordinates, KernelMapMethod method);

// Per-column bounds of an [N, 4] integer tensor on any device (one small device-to-host copy).
CoordinateBounds coordinate_bounds(const at::Tensor& coordinates);
// Tensor-op key packing on the coordinates' device: [N, 4] int32 -> [N] int64, and back. Rows must lie inside
// the packing's bounds.
at::Tensor pack_coordinate_keys(const at::Tensor& coordinates, const KeyPacking& packing);
at::Tensor unpack_coordinate_keys(const at::Tensor& keys, const KeyPacking& packing);

// Throws psa::Error unless `coordinates` is a 2-D integer tensor with 4 columns; `what` names it in the message.
void check_coordinate_tensor(const at::Tensor& coordinates, const char* what);

}  // namespace psa::trainer
