#pragma once
// Helpers shared by the trainer tests: random sparse grids and a dense-grid view of a sparse tensor, so every
// sparse operator can be checked against torch's dense conv3d / conv_transpose3d on the active sites.
#include <ATen/ATen.h>

#include <array>
#include <cstdint>
#include <algorithm>
#include <random>
#include <set>
#include <vector>

#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer::test_util {

// Distinct random (batch, x, y, z) rows: each batch entry gets about density * extent^3 voxels inside a box of
// `extent` voxels per axis whose corner is `origin`. Rows come out in random order.
inline at::Tensor random_coordinates(int batch, int extent, double density, std::array<int, 3> origin, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::bernoulli_distribution take(density);
  std::vector<std::array<std::int32_t, 4>> rows;
  for (int b = 0; b < batch; ++b)
    for (int x = 0; x < extent; ++x)
      for (int y = 0; y < extent; ++y)
        for (int z = 0; z < extent; ++z)
          if (take(rng)) rows.push_back({b, origin[0] + x, origin[1] + y, origin[2] + z});
  if (rows.empty()) rows.push_back({0, origin[0], origin[1], origin[2]});
  std::shuffle(rows.begin(), rows.end(), rng);
  std::vector<std::int32_t> flat;
  for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
  at::Tensor t = at::from_blob(flat.data(), {static_cast<std::int64_t>(rows.size()), 4}, at::kInt).clone();
  return t;
}

// A dense grid [B, C, D, H, W] whose cell (b, i, j, k) holds coordinate (b, origin + (i, j, k)).
struct DenseGrid {
  std::array<std::int64_t, 3> origin{};  // coordinate of cell (0, 0, 0)
  std::array<std::int64_t, 3> size{};    // cells per axis
  std::int64_t batch = 0;

  // Flat cell index of each coordinate row ([N] int64); every row must lie inside the grid.
  at::Tensor cell_index(const at::Tensor& coordinates) const {
    const at::Tensor c = coordinates.to(at::kLong);
    at::Tensor idx = c.select(1, 0).clone();
    for (int a = 0; a < 3; ++a) idx = idx * size[static_cast<std::size_t>(a)] + (c.select(1, a + 1) - origin[static_cast<std::size_t>(a)]);
    return idx;
  }
  // Scatters features [N, C] into a zero dense tensor (not differentiable; the caller makes it a leaf).
  at::Tensor scatter(const at::Tensor& coordinates, const at::Tensor& features) const {
    const std::int64_t cells = batch * size[0] * size[1] * size[2];
    at::Tensor flat = at::zeros({cells, features.size(1)}, features.options());
    flat.index_copy_(0, cell_index(coordinates), features.detach());
    return flat.view({batch, size[0], size[1], size[2], features.size(1)}).permute({0, 4, 1, 2, 3}).contiguous();
  }
  // Rows of a dense [B, C, D, H, W] tensor at the coordinates: [N, C].
  at::Tensor gather(const at::Tensor& dense, const at::Tensor& coordinates) const {
    const at::Tensor flat = dense.permute({0, 2, 3, 4, 1}).reshape({-1, dense.size(1)});
    return flat.index_select(0, cell_index(coordinates));
  }
};

// The tightest grid holding `coordinates` whose origin is a multiple of `align`, grown by `margin` cells at the
// high end of every axis.
inline DenseGrid grid_for(const at::Tensor& coordinates, std::int64_t align, std::int64_t margin, std::int64_t batch) {
  DenseGrid g;
  g.batch = batch;
  const at::Tensor lo = std::get<0>(coordinates.to(at::kLong).min(0)), hi = std::get<0>(coordinates.to(at::kLong).max(0));
  for (int a = 0; a < 3; ++a) {
    const std::int64_t l = lo[a + 1].item<std::int64_t>(), h = hi[a + 1].item<std::int64_t>();
    const std::int64_t o = (l >= 0 ? l / align : -((-l + align - 1) / align)) * align;
    g.origin[static_cast<std::size_t>(a)] = o;
    g.size[static_cast<std::size_t>(a)] = h - o + 1 + margin;
  }
  return g;
}

inline double max_abs_diff(const at::Tensor& a, const at::Tensor& b) {
  if (a.numel() == 0 && b.numel() == 0) return 0.0;
  return (a - b).abs().max().item<double>();
}

}  // namespace psa::trainer::test_util
