#include "psa/trainer/kernel_map.hpp"

#include <ATen/ops/cat.h>
#include <ATen/ops/full.h>
#include <ATen/ops/nonzero.h>

#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

std::vector<std::array<std::int64_t, 3>> kernel_offsets(int kernel_size, int dilation, bool centred) {
  const std::int64_t half = centred ? (kernel_size - 1) / 2 : 0;
  std::vector<std::array<std::int64_t, 3>> offsets;
  offsets.reserve(static_cast<std::size_t>(kernel_size) * kernel_size * kernel_size);
  for (std::int64_t x = 0; x < kernel_size; ++x)
    for (std::int64_t y = 0; y < kernel_size; ++y)
      for (std::int64_t z = 0; z < kernel_size; ++z)
        offsets.push_back({(x - half) * dilation, (y - half) * dilation, (z - half) * dilation});
  return offsets;
}

namespace {

// One offset's pairs re-sorted by input row. Input rows are unique within an offset, so a scatter into a
// dense row table and a compaction sort them in O(rows) with tensor ops on any device.
std::pair<at::Tensor, at::Tensor> sort_pairs_by_input(const at::Tensor& in, const at::Tensor& out, std::int64_t in_rows) {
  if (in.size(0) == 0) return {in, out};
  at::Tensor slot = at::full({in_rows}, -1, in.options());
  slot.index_copy_(0, in, out);
  const at::Tensor rows = at::nonzero(slot.ge(0)).squeeze(1);
  return {rows, slot.index_select(0, rows)};
}

}  // namespace

KernelMap build_kernel_map(const CoordinateIndex& in, const at::Tensor& out_coordinates, const KernelMapKey& key) {
  if (key.kernel_size < 1 || key.dilation < 1 || key.in_stride < 1 || key.out_stride < 1)
    throw UsageError("kernel map needs kernel size, dilation and strides >= 1, got kernel " + std::to_string(key.kernel_size) + ", dilation " +
                     std::to_string(key.dilation) + ", strides " + std::to_string(key.in_stride) + " -> " + std::to_string(key.out_stride));
  if (key.out_stride % key.in_stride != 0)
    throw UsageError("output stride " + std::to_string(key.out_stride) + " is not a multiple of input stride " + std::to_string(key.in_stride));
  if (key.out_stride == key.in_stride && key.kernel_size % 2 == 0)
    throw UsageError("a stride-1 (submanifold) convolution needs an odd kernel size, got " + std::to_string(key.kernel_size));
  check_coordinate_tensor(out_coordinates, "output coordinates");
  const auto build = [&](std::int64_t offsets) {
    return in.method == KernelMapMethod::cpu_hash ? detail::build_kernel_map_hash(in, out_coordinates, key, offsets)
                                                  : detail::build_kernel_map_sorted(in, out_coordinates, key, offsets);
  };
  const std::int64_t volume = static_cast<std::int64_t>(key.kernel_size) * key.kernel_size * key.kernel_size, centre = volume / 2;
  const bool same_level = key.in_stride == key.out_stride && in.rows == out_coordinates.size(0);
  KernelMap map = build(same_level ? centre + 1 : volume);
  bool identity = false;
  if (same_level) {
    // The centre tap of a submanifold map on one set pairs every row with itself; the convolution then skips
    // its gather and scatter. Checked rather than assumed: it also proves that both sides are the same set,
    // which the mirroring below needs.
    const std::int64_t begin = map.offset_begin[static_cast<std::size_t>(centre)];
    identity = map.pairs_at(centre) == map.out_rows &&
               (map.out_rows == 0 || map.in_index.slice(0, begin, begin + map.out_rows).equal(map.out_index.slice(0, begin, begin + map.out_rows)));
    if (!identity) map = build(volume);
  }
  const std::int64_t computed = identity ? centre + 1 : volume;
  std::vector<at::Tensor> in_fwd, out_fwd, in_rev, out_rev;  // per offset, sorted by output / by input row
  for (std::int64_t k = 0; k < computed; ++k) {
    const std::int64_t b = map.offset_begin[static_cast<std::size_t>(k)], e = map.offset_begin[static_cast<std::size_t>(k + 1)];
    in_fwd.push_back(map.in_index.slice(0, b, e));
    out_fwd.push_back(map.out_index.slice(0, b, e));
    auto [in_sorted, out_of_in] = sort_pairs_by_input(in_fwd.back(), out_fwd.back(), map.in_rows);
    in_rev.push_back(in_sorted);
    out_rev.push_back(out_of_in);
  }
  if (identity) {
    map.identity_offset = centre;
    // Tap t and tap -t = volume - 1 - t are mirrors: pair (i, o) at one is pair (o, i) at the other, so the
    // output-sorted pairs of a mirrored tap are the input-sorted pairs of its partner, swapped, and vice versa.
    for (std::int64_t k = centre + 1; k < volume; ++k) {
      const auto m = static_cast<std::size_t>(volume - 1 - k);
      in_fwd.push_back(out_rev[m]);
      out_fwd.push_back(in_rev[m]);
      in_rev.push_back(out_fwd[m]);
      out_rev.push_back(in_fwd[m]);
      map.offset_begin[static_cast<std::size_t>(k + 1)] = map.offset_begin[static_cast<std::size_t>(k)] + in_fwd[m].size(0);
    }
  }
  map.in_index = at::cat(in_fwd);
  map.out_index = at::cat(out_fwd);
  map.in_index_by_in = at::cat(in_rev);
  map.out_index_by_in = at::cat(out_rev);
  return map;
}

}  // namespace psa::trainer
