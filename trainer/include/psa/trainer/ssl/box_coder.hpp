#pragma once
// The 8-value box target code of PSA-SSL's box-regression head (PCDet PointResidualCoder with a mean-size
// anchor): each foreground voxel regresses its cluster's box relative to an anchor box of fixed
// size centred at the voxel.
//   xt = (xg - xa) / d, yt = (yg - ya) / d, zt = (zg - za) / h_a      d = sqrt(l_a^2 + w_a^2)
//   lt = ln(l_g / l_a), wt = ln(w_g / w_a), ht = ln(h_g / h_a)        sizes clamped to >= min_size first
//   ct = cos(heading_g), st = sin(heading_g)
#include <ATen/core/Tensor.h>

namespace psa::trainer {

inline constexpr int kBoxCodeSize = 8;  // x, y, z, log l, log w, log h, cos heading, sin heading

struct BoxCoderParams {
  double anchor_length = 1.0;  // anchor box l in metres; PSA's mean_size [[1, 1, 1]]
  double anchor_width = 1.0;   // anchor box w in metres; same source
  double anchor_height = 1.0;  // anchor box h in metres; same source
  double min_size = 1e-5;      // box sizes are clamped to at least this (metres) before the log; PCDet's clamp

  // Throws psa::UsageError naming the field when a size is not positive and finite.
  void validate() const;
};

// anchor_xyz [N, 3] (the voxel's x, y, z), boxes [N, 7] (x, y, z, l, w, h, heading) -> codes [N, 8] in the
// dtype and on the device of `boxes`. Throws psa::Error for bad shapes, naming the sizes.
at::Tensor encode_box_targets(const at::Tensor& anchor_xyz, const at::Tensor& boxes, const BoxCoderParams& params = {});

// The inverse: codes [N, 8] -> boxes [N, 7] with heading = atan2(st, ct) in (-pi, pi]. The (ct, st) pair need
// not be unit length (a prediction rarely is).
at::Tensor decode_box_targets(const at::Tensor& anchor_xyz, const at::Tensor& codes, const BoxCoderParams& params = {});

}  // namespace psa::trainer
