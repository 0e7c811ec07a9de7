// Device-agnostic kernel-map builder: every (output row, offset) query becomes a packed key, searchsorted finds
// it among the input set's sorted keys, and nonzero over each offset's hit mask emits that offset's pairs
// sorted by output row. Only tensor ops, so it runs unchanged on CUDA.
#include <ATen/ops/cat.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/nonzero.h>
#include <ATen/ops/searchsorted.h>
#include <ATen/ops/zeros.h>

#include "psa/common/error.hpp"
#include "psa/trainer/kernel_map.hpp"

namespace psa::trainer::detail {

namespace {

at::Tensor host_long_tensor(std::vector<std::int64_t> values, std::vector<std::int64_t> shape, const c10::Device& device) {
  return at::from_blob(values.data(), shape, at::TensorOptions().dtype(at::kLong)).clone().to(device);
}

}  // namespace

KernelMap build_kernel_map_sorted(const CoordinateIndex& in, const at::Tensor& out_coordinates, const KernelMapKey& key,
                                  std::int64_t offsets_to_build) {
  if (in.rows > 0 && !in.sorted_keys.defined()) throw Error("kernel map: the input index has no sorted keys");
  const bool centred = key.out_stride == key.in_stride;
  const std::int64_t scale = key.out_stride / key.in_stride;
  const auto offsets = kernel_offsets(key.kernel_size, key.dilation, centred);
  const auto kernel_volume = static_cast<std::int64_t>(offsets.size());
  const c10::Device device = out_coordinates.device();
  const std::int64_t out_rows = out_coordinates.size(0);

  KernelMap map;
  map.key = key;
  map.kernel_volume = kernel_volume;
  map.in_rows = in.rows;
  map.out_rows = out_rows;
  map.offset_begin.assign(static_cast<std::size_t>(kernel_volume + 1), 0);
  if (out_rows == 0 || in.rows == 0) {
    map.in_index = at::zeros({0}, at::TensorOptions().dtype(at::kLong).device(device));
    map.out_index = map.in_index.clone();
    return map;
  }

  // One offset at a time keeps every temporary at [out_rows, 4]. Packing is linear, so a tap moves every key by
  // the same amount; only the per-axis range check differs per row.
  const KeyPacking& packing = in.packing;
  std::vector<std::int64_t> scales = {1, scale, scale, scale}, origin(packing.origin().begin(), packing.origin().end()),
                            span(packing.span().begin(), packing.span().end()), multiplier(packing.multiplier().begin(), packing.multiplier().end());
  const at::Tensor relative = out_coordinates.to(at::kLong)
                                  .mul(host_long_tensor(scales, {1, kCoordinateColumns}, device))
                                  .sub_(host_long_tensor(origin, {1, kCoordinateColumns}, device));
  const at::Tensor span_row = host_long_tensor(span, {1, kCoordinateColumns}, device);
  const at::Tensor base_keys = relative.mul(host_long_tensor(multiplier, {1, kCoordinateColumns}, device)).sum(1);

  std::vector<at::Tensor> in_parts, out_parts;
  for (std::int64_t k = 0; k < kernel_volume; ++k) {
    if (k >= offsets_to_build) {
      map.offset_begin[static_cast<std::size_t>(k + 1)] = map.offset_begin[static_cast<std::size_t>(k)];
      continue;
    }
    const auto& tap = offsets[static_cast<std::size_t>(k)];
    std::vector<std::int64_t> shift = {0, tap[0], tap[1], tap[2]};
    const at::Tensor moved = relative.add(host_long_tensor(shift, {1, kCoordinateColumns}, device));
    const at::Tensor inside = moved.ge(0).logical_and_(moved.lt(span_row)).all(1);
    std::int64_t delta = 0;
    for (int a = 0; a < 3; ++a) delta += tap[static_cast<std::size_t>(a)] * packing.multiplier()[static_cast<std::size_t>(a + 1)];
    const at::Tensor keys = base_keys.add(delta);
    const at::Tensor position = at::searchsorted(in.sorted_keys, keys).clamp_max_(in.rows - 1);
    const at::Tensor hit = inside.logical_and_(in.sorted_keys.index_select(0, position).eq(keys));
    const at::Tensor rows = at::nonzero(hit).squeeze(1);  // ascending output rows
    out_parts.push_back(rows);
    in_parts.push_back(in.sorted_rows.index_select(0, position.index_select(0, rows)));
    map.offset_begin[static_cast<std::size_t>(k + 1)] = map.offset_begin[static_cast<std::size_t>(k)] + rows.size(0);
  }
  map.in_index = at::cat(in_parts);
  map.out_index = at::cat(out_parts);
  return map;
}

}  // namespace psa::trainer::detail
