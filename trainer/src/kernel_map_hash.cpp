// CPU kernel-map builder: one hash lookup per (output row, offset), in parallel over fixed row chunks, then a
// prefix sum so each offset's pairs come out sorted by output row, exactly like the sorted-search builder.
#include <ATen/Parallel.h>
#include <ATen/ops/empty.h>

#include <algorithm>

#include "psa/common/error.hpp"
#include "psa/trainer/kernel_map.hpp"

namespace psa::trainer::detail {

KernelMap build_kernel_map_hash(const CoordinateIndex& in, const at::Tensor& out_coordinates, const KernelMapKey& key,
                                std::int64_t offsets_to_build) {
  if (!in.hash) throw Error("kernel map: the input index has no hash table");
  const bool centred = key.out_stride == key.in_stride;
  const std::int64_t scale = key.out_stride / key.in_stride;
  const auto offsets = kernel_offsets(key.kernel_size, key.dilation, centred);
  const auto kernel_volume = static_cast<std::int64_t>(offsets.size());
  const std::int64_t built = std::min(offsets_to_build, kernel_volume);

  const at::Tensor out_c = out_coordinates.to(at::kInt).contiguous();
  const std::int32_t* out_rows_ptr = out_c.data_ptr<std::int32_t>();
  const std::int64_t out_rows = out_c.size(0);

  KernelMap map;
  map.key = key;
  map.kernel_volume = kernel_volume;
  map.in_rows = in.rows;
  map.out_rows = out_rows;

  // A fixed chunk count (not the thread count) keeps the work split independent of the machine.
  constexpr std::int64_t kRowsPerChunk = 2048;
  const std::int64_t chunks = (out_rows + kRowsPerChunk - 1) / kRowsPerChunk;
  std::vector<std::int32_t> neighbour(static_cast<std::size_t>(out_rows * kernel_volume));
  std::vector<std::int64_t> chunk_count(static_cast<std::size_t>(chunks * kernel_volume), 0);
  const CoordinateHash& hash = *in.hash;
  const KeyPacking& packing = in.packing;

  at::parallel_for(0, chunks, 1, [&](std::int64_t c0, std::int64_t c1) {
    for (std::int64_t c = c0; c < c1; ++c) {
      std::int64_t* count = chunk_count.data() + c * kernel_volume;
      const std::int64_t r1 = std::min(out_rows, (c + 1) * kRowsPerChunk);
      for (std::int64_t r = c * kRowsPerChunk; r < r1; ++r) {
        const std::int32_t* p = out_rows_ptr + r * kCoordinateColumns;
        std::int32_t* nb = neighbour.data() + r * kernel_volume;
        for (std::int64_t k = 0; k < built; ++k) {
          const std::int64_t q[kCoordinateColumns] = {p[0], scale * p[1] + offsets[k][0], scale * p[2] + offsets[k][1], scale * p[3] + offsets[k][2]};
          const std::int64_t row = packing.contains(q) ? hash.find(packing.pack(q)) : -1;
          nb[k] = static_cast<std::int32_t>(row);
          count[k] += row >= 0;
        }
      }
    }
  });

  // Pair position of chunk c's first pair at offset k: all pairs of lower offsets, then lower chunks.
  map.offset_begin.assign(static_cast<std::size_t>(kernel_volume + 1), 0);
  std::vector<std::int64_t> chunk_start(static_cast<std::size_t>(chunks * kernel_volume));
  std::int64_t total = 0;
  for (std::int64_t k = 0; k < kernel_volume; ++k) {
    map.offset_begin[static_cast<std::size_t>(k)] = total;
    for (std::int64_t c = 0; c < chunks; ++c) {
      chunk_start[static_cast<std::size_t>(c * kernel_volume + k)] = total;
      total += chunk_count[static_cast<std::size_t>(c * kernel_volume + k)];
    }
  }
  map.offset_begin[static_cast<std::size_t>(kernel_volume)] = total;

  map.in_index = at::empty({total}, at::TensorOptions().dtype(at::kLong));
  map.out_index = at::empty({total}, at::TensorOptions().dtype(at::kLong));
  std::int64_t* in_idx = map.in_index.data_ptr<std::int64_t>();
  std::int64_t* out_idx = map.out_index.data_ptr<std::int64_t>();
  at::parallel_for(0, chunks, 1, [&](std::int64_t c0, std::int64_t c1) {
    std::vector<std::int64_t> cursor(static_cast<std::size_t>(kernel_volume));
    for (std::int64_t c = c0; c < c1; ++c) {
      std::copy_n(chunk_start.begin() + c * kernel_volume, kernel_volume, cursor.begin());
      const std::int64_t r1 = std::min(out_rows, (c + 1) * kRowsPerChunk);
      for (std::int64_t r = c * kRowsPerChunk; r < r1; ++r) {
        const std::int32_t* nb = neighbour.data() + r * kernel_volume;
        for (std::int64_t k = 0; k < built; ++k) {
          if (nb[k] < 0) continue;
          const std::int64_t at = cursor[static_cast<std::size_t>(k)]++;
          in_idx[at] = nb[k];
          out_idx[at] = r;
        }
      }
    }
  });
  return map;
}

}  // namespace psa::trainer::detail
