#pragma once
// The building blocks of a CenterPoint-style detection head on a bird's-eye-view map: the BEV grid, training
// targets (a Gaussian heat map per class around each box centre plus per-centre regression targets), the losses
// (CornerNet's penalty-reduced focal loss, an L1 loss at the centre cells) and the decoding of predictions into
// boxes (local maxima of the heat map, then the regressed offset, height, size and heading).
// Tensor code is device-agnostic: targets are built on the CPU and moved with .to(device); losses and decoding run
// wherever their inputs are (decoding returns boxes on the host for NMS).
#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <vector>

#include "psa/common/box3d.hpp"

namespace psa::trainer::det {

// Regression channels per centre: offset within the cell (2), z (1), log l, log w, log h (3), sin, cos of yaw (2).
inline constexpr int kCenterRegression = 8;

struct BevGrid {
  double x_min = 0.0, x_max = 70.4;    // m, forward range in the LiDAR frame (OpenPCDet's KITTI range)
  double y_min = -40.0, y_max = 40.0;  // m, lateral range
  double cell = 0.4;                   // m per BEV cell: stride 4 of a 0.1 m voxel grid

  std::int64_t rows() const;  // cells along x
  std::int64_t cols() const;  // cells along y
  void validate() const;      // psa::UsageError naming the field
  bool operator==(const BevGrid&) const = default;
};

struct CenterTargetParams {
  double min_overlap = 0.1;  // the IoU a box shifted by the Gaussian radius keeps (CenterPoint's 0.1)
  int min_radius = 2;        // cells; CenterPoint's floor
  int regression_radius = 0;  // cells: the regression is also learnt at the cells within this Chebyshev distance of
                              // the centre, weighted by the heat map's Gaussian there (0 = the centre only, CenterPoint)
};

// CornerNet's radius (in cells) within which a corner shift keeps IoU >= min_overlap for a box of length x width
// cells: the smallest of its three cases.
double gaussian_radius(double length_cells, double width_cells, double min_overlap);

struct GtObject {
  Box3D box;      // LiDAR frame
  int cls = 0;    // class index, 0..classes-1
};

struct CenterTargets {
  at::Tensor heatmap;     // [classes, rows, cols] float in [0, 1]; 1 exactly at each centre cell
  at::Tensor index;       // [K] int64: row * cols + col of each regression cell (with radius 0: each kept object's centre)
  at::Tensor regression;  // [K, kCenterRegression] float: the box as seen from that cell (the offset is the cell's own)
  at::Tensor cls;         // [K] int64
  at::Tensor weight;      // [K] float: each cell's share of its object's regression loss; an object's cells sum to 1
  std::int64_t objects = 0;  // kept objects (K with radius 0)
};

// Targets for one frame on the CPU. Objects whose centre lies outside the grid, or whose class is out of range, are
// left out (they count as background); psa::Error names the object for a non-finite box or a non-positive size.
CenterTargets make_center_targets(const std::vector<GtObject>& objects, int classes, const BevGrid& grid, const CenterTargetParams& params = {});

// Penalty-reduced focal loss (CornerNet, used by CenterPoint) of heat-map logits [B, C, H, W] against targets of the
// same shape: -(1-p)^alpha log p at centres, -(1-t)^beta p^alpha log(1-p) elsewhere, summed and divided by the
// number of centres (at least 1). alpha 2, beta 4.
at::Tensor center_focal_loss(const at::Tensor& logits, const at::Tensor& target, double alpha = 2.0, double beta = 4.0);

// The two halves of center_focal_loss: the summed penalty and the number of centres (target == 1), so that data-
// parallel training can divide by the count over every rank's frames.
struct FocalLossParts {
  at::Tensor sum;      // scalar, differentiable in the logits
  at::Tensor centres;  // scalar, float
};
FocalLossParts center_focal_loss_parts(const at::Tensor& logits, const at::Tensor& target, double alpha = 2.0, double beta = 4.0);

// Sum of |prediction - target| at the centre cells, divided by the number of centres (at least 1). prediction
// [kCenterRegression, H, W] for one frame; index and target from make_center_targets (on prediction's device).
at::Tensor center_regression_loss(const at::Tensor& prediction, const at::Tensor& index, const at::Tensor& target);

// The weighted sum of |prediction - target| over the regression cells, not divided: sum_k weight[k] * L1_k, so that
// with make_center_targets' weights every object adds its weighted mean L1 once whatever its number of cells.
at::Tensor center_regression_loss_sum(const at::Tensor& prediction, const at::Tensor& index, const at::Tensor& target, const at::Tensor& weight);

struct Detection {
  Box3D box;
  int cls = 0;
  double score = 0;
};

// Boxes of one frame from heat-map logits [C, H, W] and regression [kCenterRegression, H, W]: cells that are the
// maximum of their 3 x 3 neighbourhood in their class, the `top_k` highest (sigmoid) scores over all classes,
// those above `min_score`. Sorted by score, highest first.
std::vector<Detection> decode_centers(const at::Tensor& logits, const at::Tensor& regression, const BevGrid& grid, int top_k = 100,
                                      double min_score = 0.1);
// The same with the regression computed only where it is needed: `regression_at(cells)` gets the flat cells
// (row * cols + col, [K] int64) of the top-k peaks and returns their rows [K, kCenterRegression].
std::vector<Detection> decode_centers(const at::Tensor& logits, const std::function<at::Tensor(const at::Tensor&)>& regression_at,
                                      const BevGrid& grid, int top_k = 100, double min_score = 0.1);

}  // namespace psa::trainer::det
