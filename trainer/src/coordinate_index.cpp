#include "psa/trainer/coordinate_index.hpp"

#include <ATen/ops/empty.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/nonzero.h>

#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

std::string format_row(const std::int32_t* c) {
  std::string s = "(";  // appended piecewise: GCC 12 warns falsely (-Wrestrict) on "literal" + std::string
  for (int i = 0; i < kCoordinateColumns; ++i) s.append(i ? ", " : "").append(std::to_string(c[i]));
  return s.append(")");
}

std::string format_row(const at::Tensor& coordinates, std::int64_t row) {
  const at::Tensor r = coordinates[row].to(at::kCPU).to(at::kInt).contiguous();
  return format_row(r.data_ptr<std::int32_t>());
}

at::Tensor packing_row(const std::array<std::int64_t, kCoordinateColumns>& values, const at::Tensor& like) {
  auto host = values;  // from_blob needs a mutable pointer; clone() copies before it goes out of scope
  return at::from_blob(host.data(), {kCoordinateColumns}, at::TensorOptions().dtype(at::kLong)).clone().to(like.device());
}

}  // namespace

KernelMapMethod resolve_kernel_map_method(KernelMapMethod method, const c10::Device& device) {
  if (method == KernelMapMethod::automatic) return device.is_cpu() ? KernelMapMethod::cpu_hash : KernelMapMethod::sorted_search;
  if (method == KernelMapMethod::cpu_hash && !device.is_cpu())
    throw UsageError("kernel-map method cpu_hash needs CPU coordinates, these are on " + device.str());
  return method;
}

void check_coordinate_tensor(const at::Tensor& coordinates, const char* what) {
  if (!coordinates.defined()) throw Error(std::string(what) + " is an undefined tensor");
  if (coordinates.dim() != 2 || coordinates.size(1) != kCoordinateColumns)
    throw Error(std::string(what) + " must be [N, 4] (batch, x, y, z), got " + std::to_string(coordinates.dim()) + "-D with sizes " +
                c10::str(coordinates.sizes()));
  if (!at::isIntegralType(coordinates.scalar_type(), /*includeBool=*/false))
    throw Error(std::string(what) + " must hold integers, got " + std::string(c10::toString(coordinates.scalar_type())));
}

CoordinateBounds coordinate_bounds(const at::Tensor& coordinates) {
  CoordinateBounds b;
  if (coordinates.size(0) == 0) return b;
  const at::Tensor lo = coordinates.amin(0).to(at::kCPU).to(at::kLong).contiguous();
  const at::Tensor hi = coordinates.amax(0).to(at::kCPU).to(at::kLong).contiguous();
  for (int i = 0; i < kCoordinateColumns; ++i) {
    b.min[i] = lo.data_ptr<std::int64_t>()[i];
    b.max[i] = hi.data_ptr<std::int64_t>()[i];
  }
  b.empty = false;
  return b;
}

at::Tensor pack_coordinate_keys(const at::Tensor& coordinates, const KeyPacking& packing) {
  const at::Tensor origin = packing_row(packing.origin(), coordinates);
  const at::Tensor multiplier = packing_row(packing.multiplier(), coordinates);
  return coordinates.to(at::kLong).sub(origin).mul_(multiplier).sum(1);
}

at::Tensor unpack_coordinate_keys(const at::Tensor& keys, const KeyPacking& packing) {
  const at::Tensor origin = packing_row(packing.origin(), keys);
  const at::Tensor multiplier = packing_row(packing.multiplier(), keys);
  const at::Tensor span = packing_row(packing.span(), keys);
  return keys.unsqueeze(1).div(multiplier, "floor").remainder_(span).add_(origin).to(at::kInt);
}

CoordinateIndex build_coordinate_index(const at::Tensor& coordinates, KernelMapMethod method) {
  check_coordinate_tensor(coordinates, "coordinates");
  CoordinateIndex index;
  index.method = resolve_kernel_map_method(method, coordinates.device());
  index.rows = coordinates.size(0);
  index.packing = KeyPacking(coordinate_bounds(coordinates));

  if (index.method == KernelMapMethod::cpu_hash) {
    const at::Tensor c = coordinates.to(at::kInt).contiguous();
    const std::int32_t* rows = c.data_ptr<std::int32_t>();
    auto hash = std::make_shared<CoordinateHash>(index.rows);
    for (std::int64_t r = 0; r < index.rows; ++r) {
      std::int64_t v[kCoordinateColumns];
      for (int i = 0; i < kCoordinateColumns; ++i) v[i] = rows[r * kCoordinateColumns + i];
      const std::int64_t previous = hash->insert(index.packing.pack(v), r);
      if (previous >= 0)
        throw Error("duplicate coordinate " + format_row(rows + r * kCoordinateColumns) + " in rows " + std::to_string(previous) + " and " +
                    std::to_string(r) + " (voxelise to merge points that share a voxel)");
    }
    index.hash = std::move(hash);
    return index;
  }

  const at::Tensor keys = pack_coordinate_keys(coordinates, index.packing);
  auto [sorted, order] = keys.sort(/*stable=*/true, /*dim=*/0, /*descending=*/false);
  if (index.rows > 1) {
    const at::Tensor same = sorted.slice(0, 1).eq(sorted.slice(0, 0, index.rows - 1));
    const at::Tensor where = at::nonzero(same);
    if (where.size(0) > 0) {
      const std::int64_t j = where[0][0].item<std::int64_t>();
      const std::int64_t a = order[j].item<std::int64_t>(), b = order[j + 1].item<std::int64_t>();
      throw Error("duplicate coordinate " + format_row(coordinates, a) + " in rows " + std::to_string(a) + " and " + std::to_string(b) +
                  " (voxelise to merge points that share a voxel)");
    }
  }
  index.sorted_keys = sorted;
  index.sorted_rows = order;
  return index;
}

}  // namespace psa::trainer
