#pragma once
// Kernel maps: for one convolution, the (input row, output row) pairs of every kernel offset. Built by the
// coordinate manager once per (input stride, output stride, kernel size, dilation) and shared by every
// convolution at that level, forward and transposed.
#include <ATen/core/Tensor.h>

#include <array>
#include <compare>
#include <cstdint>
#include <vector>

#include "psa/trainer/coordinate_index.hpp"

namespace psa::trainer {

struct KernelMapKey {
  int in_stride = 1;    // tensor stride of the set the map reads from (the finer set for strided maps)
  int out_stride = 1;   // tensor stride of the set it writes to; a multiple of in_stride
  int kernel_size = 3;  // taps per axis
  int dilation = 1;     // spacing of taps, in voxels of the input level
  auto operator<=>(const KernelMapKey&) const = default;
};

// Pairs are grouped by kernel offset, and for a fixed offset every input row and every output row occurs at
// most once. The pairs are stored twice: sorted by output row within each offset (for walks that write
// outputs) and sorted by input row (for walks that write inputs: transposed convolutions and the feature
// gradient). The CPU kernels give each thread a contiguous range of the rows they write and binary-search
// every offset for it, so threads never write the same row and need neither atomics nor a barrier per offset.
struct KernelMap {
  KernelMapKey key;                        // what the map was built for
  std::int64_t kernel_volume = 0;          // kernel_size^3 offsets
  std::int64_t in_rows = 0;                // rows of the input coordinate set
  std::int64_t out_rows = 0;               // rows of the output coordinate set
  std::vector<std::int64_t> offset_begin;  // kernel_volume + 1 entries on the host: offset k owns [begin[k], begin[k+1])
  at::Tensor in_index;                     // [pairs] int64 input rows, on the coordinates' device; sorted by output row
  at::Tensor out_index;                    // [pairs] int64 output rows, ascending within each offset
  at::Tensor in_index_by_in;               // the same pairs sorted by input row: input rows, ascending within each offset
  at::Tensor out_index_by_in;              // the output row of each of those pairs
  std::int64_t identity_offset = -1;       // offset whose pairs are (r, r) for every row (submanifold centre), or -1

  std::int64_t pairs() const { return offset_begin.empty() ? 0 : offset_begin.back(); }
  std::int64_t pairs_at(std::int64_t k) const { return offset_begin[k + 1] - offset_begin[k]; }
};

// Offset k = (kx * K + ky) * K + kz (x slowest), the element order of a dense conv3d weight [.., kD, kH, kW]
// with x, y, z as D, H, W. Centred (stride 1, odd K): taps -(K-1)/2 .. (K-1)/2 times dilation. Otherwise
// (strided): taps 0 .. K-1 times dilation, so output p reads input stride * p + tap, like a dense strided conv.
std::vector<std::array<std::int64_t, 3>> kernel_offsets(int kernel_size, int dilation, bool centred);

// Builds the map from `in` (the lookup over the input set) for the output set `out_coordinates`; the method
// is the one `in` was built with. Throws psa::UsageError for a bad key (even kernel at stride 1, stride that
// is not a multiple, non-positive sizes).
KernelMap build_kernel_map(const CoordinateIndex& in, const at::Tensor& out_coordinates, const KernelMapKey& key);

namespace detail {
// The two builders, for offsets [0, offsets_to_build) (later offsets get no pairs); both return identical
// pairs in identical order, sorted by output row (the *_by_in orders are left for build_kernel_map).
KernelMap build_kernel_map_hash(const CoordinateIndex& in, const at::Tensor& out_coordinates, const KernelMapKey& key,
                                std::int64_t offsets_to_build);
KernelMap build_kernel_map_sorted(const CoordinateIndex& in, const at::Tensor& out_coordinates, const KernelMapKey& key,
                                  std::int64_t offsets_to_build);
}  // namespace detail

}  // namespace psa::trainer
