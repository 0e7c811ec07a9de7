#include "psa/trainer/det/center_head.hpp"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer::det {

std::int64_t BevGrid::rows() const { return static_cast<std::int64_t>(std::llround((x_max - x_min) / cell)); }
std::int64_t BevGrid::cols() const { return static_cast<std::int64_t>(std::llround((y_max - y_min) / cell)); }

void BevGrid::validate() const {
  if (!(cell > 0) || !std::isfinite(cell)) throw UsageError("BEV grid cell must be > 0 m, got " + std::to_string(cell));
  if (!(x_max > x_min) || !(y_max > y_min) || !std::isfinite(x_min + x_max + y_min + y_max))
    throw UsageError("BEV grid range must be finite with max > min, got x " + std::to_string(x_min) + ".." + std::to_string(x_max) + ", y " +
                     std::to_string(y_min) + ".." + std::to_string(y_max));
  if (rows() < 1 || cols() < 1) throw UsageError("BEV grid has no cells at a " + std::to_string(cell) + " m cell size");
}

double gaussian_radius(double length, double width, double o) {
  if (!(o > 0 && o < 1)) throw UsageError("gaussian_radius min_overlap must lie in (0, 1), got " + std::to_string(o));
  // Three ways to move the two corners: both outward, both inward, one in and one out (CornerNet, section 3.2).
  const double b1 = length + width, c1 = width * length * (1 - o) / (1 + o);
  const double r1 = (b1 + std::sqrt(b1 * b1 - 4 * c1)) / 2;
  const double b2 = 2 * (length + width), c2 = (1 - o) * width * length;
  const double r2 = (b2 + std::sqrt(b2 * b2 - 16 * c2)) / 2;
  const double a3 = 4 * o, b3 = -2 * o * (length + width), c3 = (o - 1) * width * length;
  const double r3 = (b3 + std::sqrt(b3 * b3 - 4 * a3 * c3)) / 2;
  return std::min({r1, r2, r3});
}

CenterTargets make_center_targets(const std::vector<GtObject>& objects, int classes, const BevGrid& grid, const CenterTargetParams& params) {
  grid.validate();
  if (classes < 1) throw UsageError("center targets need at least one class, got " + std::to_string(classes));
  if (params.min_radius < 0) throw UsageError("center targets min_radius must be >= 0, got " + std::to_string(params.min_radius));
  const std::int64_t rows = grid.rows(), cols = grid.cols();
  at::Tensor heatmap = at::zeros({classes, rows, cols}, at::kFloat);
  float* heat = heatmap.data_ptr<float>();
  if (params.regression_radius < 0) throw UsageError("center targets regression_radius must be >= 0, got " + std::to_string(params.regression_radius));
  std::vector<std::int64_t> index, cls;
  std::vector<float> regression, weights;
  std::int64_t kept = 0;
  for (std::size_t k = 0; k < objects.size(); ++k) {
    const Box3D& b = objects[k].box;
    if (!std::isfinite(b.cx + b.cy + b.cz + b.l + b.w + b.h + b.yaw)) throw Error("center targets: object " + std::to_string(k) + " has a non-finite box");
    if (!(b.l > 0 && b.w > 0 && b.h > 0)) throw Error("center targets: object " + std::to_string(k) + " has a non-positive size");
    const int c = objects[k].cls;
    if (c < 0 || c >= classes) continue;
    const double u = (b.cx - grid.x_min) / grid.cell, v = (b.cy - grid.y_min) / grid.cell;  // centre in cells
    const auto row = static_cast<std::int64_t>(std::floor(u)), col = static_cast<std::int64_t>(std::floor(v));
    if (row < 0 || row >= rows || col < 0 || col >= cols) continue;
    const int radius = std::max(params.min_radius, static_cast<int>(gaussian_radius(b.l / grid.cell, b.w / grid.cell, params.min_overlap)));
    const double sigma = (2.0 * radius + 1.0) / 6.0;
    float* plane = heat + static_cast<std::int64_t>(c) * rows * cols;
    for (std::int64_t dr = -radius; dr <= radius; ++dr)
      for (std::int64_t dc = -radius; dc <= radius; ++dc) {
        const std::int64_t r = row + dr, q = col + dc;
        if (r < 0 || r >= rows || q < 0 || q >= cols) continue;
        const auto g = static_cast<float>(std::exp(-static_cast<double>(dr * dr + dc * dc) / (2 * sigma * sigma)));
        float& cell = plane[r * cols + q];
        cell = std::max(cell, g);
      }
    // The cells around the centre see the same box, each with its own offset; their weights are the Gaussian's
    // values there (1 at the centre), shared out so that every object weighs the same in the loss.
    const int reach = params.regression_radius;
    std::vector<double> object_weights;
    const std::size_t first = weights.size();
    for (std::int64_t dr = -reach; dr <= reach; ++dr)
      for (std::int64_t dc = -reach; dc <= reach; ++dc) {
        const std::int64_t r = row + dr, q = col + dc;
        if (r < 0 || r >= rows || q < 0 || q >= cols) continue;
        index.push_back(r * cols + q);
        cls.push_back(c);
        weights.push_back(static_cast<float>(std::exp(-static_cast<double>(dr * dr + dc * dc) / (2 * sigma * sigma))));
        const double values[kCenterRegression] = {u - static_cast<double>(r), v - static_cast<double>(q), b.cz, std::log(b.l), std::log(b.w),
                                                  std::log(b.h), std::sin(b.yaw), std::cos(b.yaw)};
        for (const double x : values) regression.push_back(static_cast<float>(x));
      }
    double total = 0;
    for (std::size_t i = first; i < weights.size(); ++i) total += weights[i];
    for (std::size_t i = first; i < weights.size(); ++i) weights[i] = static_cast<float>(weights[i] / total);
    ++kept;
  }
  CenterTargets t;
  t.heatmap = heatmap;
  const auto n = static_cast<std::int64_t>(index.size());
  t.index = at::from_blob(index.data(), {n}, at::kLong).clone();
  t.cls = at::from_blob(cls.data(), {n}, at::kLong).clone();
  t.regression = at::from_blob(regression.data(), {n, kCenterRegression}, at::kFloat).clone();
  t.weight = at::from_blob(weights.data(), {n}, at::kFloat).clone();
  t.objects = kept;
  return t;
}

at::Tensor center_focal_loss(const at::Tensor& logits, const at::Tensor& target, double alpha, double beta) {
  const FocalLossParts parts = center_focal_loss_parts(logits, target, alpha, beta);
  return parts.sum / parts.centres.clamp_min(1.0);
}

FocalLossParts center_focal_loss_parts(const at::Tensor& logits, const at::Tensor& target, double alpha, double beta) {
  if (!logits.defined() || !target.defined() || logits.sizes() != target.sizes())
    throw Error("center focal loss needs equal shapes, got logits " + (logits.defined() ? c10::str(logits.sizes()) : std::string("undefined")) +
                " and target " + (target.defined() ? c10::str(target.sizes()) : std::string("undefined")));
  const at::Tensor t = target.to(logits.options());
  // log p and log(1 - p) from the logits directly: stable where the sigmoid saturates.
  const at::Tensor log_p = at::log_sigmoid(logits), log_not_p = at::log_sigmoid(-logits);
  const at::Tensor p = at::sigmoid(logits);
  const at::Tensor positive = t.eq(1.0).to(logits.options());
  const at::Tensor pos_loss = -(1 - p).pow(alpha) * log_p * positive;
  const at::Tensor neg_loss = -(1 - t).pow(beta) * p.pow(alpha) * log_not_p * (1 - positive);
  return {pos_loss.sum() + neg_loss.sum(), positive.sum()};
}

namespace {

// [K, kCenterRegression] |prediction - target| at the index cells, after checking the shapes.
at::Tensor regression_errors(const at::Tensor& prediction, const at::Tensor& index, const at::Tensor& target) {
  if (!prediction.defined() || prediction.dim() != 3 || prediction.size(0) != kCenterRegression)
    throw Error("center regression prediction must be [" + std::to_string(kCenterRegression) + ", H, W], got " +
                (prediction.defined() ? c10::str(prediction.sizes()) : std::string("undefined")));
  if (!index.defined() || !target.defined() || index.dim() != 1 || target.dim() != 2 || target.size(0) != index.size(0) ||
      target.size(1) != kCenterRegression)
    throw Error("center regression needs index [K] and target [K, " + std::to_string(kCenterRegression) + "], got " +
                (index.defined() ? c10::str(index.sizes()) : std::string("undefined")) + " and " +
                (target.defined() ? c10::str(target.sizes()) : std::string("undefined")));
  const at::Tensor flat = prediction.reshape({kCenterRegression, -1}).index_select(1, index.to(prediction.device())).t();  // [K, 8]
  return (flat - target.to(prediction.options())).abs();
}

}  // namespace

at::Tensor center_regression_loss(const at::Tensor& prediction, const at::Tensor& index, const at::Tensor& target) {
  const at::Tensor errors = regression_errors(prediction, index, target);
  const std::int64_t k = index.size(0);
  if (k == 0) return prediction.sum() * 0.0;  // still connected to the graph
  return errors.sum() / static_cast<double>(k);
}

at::Tensor center_regression_loss_sum(const at::Tensor& prediction, const at::Tensor& index, const at::Tensor& target, const at::Tensor& weight) {
  const at::Tensor errors = regression_errors(prediction, index, target);
  if (!weight.defined() || weight.dim() != 1 || weight.size(0) != index.size(0))
    throw Error("center regression weight must be [" + std::to_string(index.size(0)) + "] like the index, got " +
                (weight.defined() ? c10::str(weight.sizes()) : std::string("undefined")));
  if (index.size(0) == 0) return prediction.sum() * 0.0;
  return (errors.sum(1) * weight.to(prediction.options())).sum();
}

std::vector<Detection> decode_centers(const at::Tensor& logits, const at::Tensor& regression, const BevGrid& grid, int top_k, double min_score) {
  grid.validate();
  if (!logits.defined() || logits.dim() != 3 || logits.size(1) != grid.rows() || logits.size(2) != grid.cols())
    throw Error("center decoding needs logits [C, " + std::to_string(grid.rows()) + ", " + std::to_string(grid.cols()) + "], got " +
                (logits.defined() ? c10::str(logits.sizes()) : std::string("undefined")));
  if (!regression.defined() || regression.dim() != 3 || regression.size(0) != kCenterRegression || regression.size(1) != logits.size(1) ||
      regression.size(2) != logits.size(2))
    throw Error("center decoding needs regression [" + std::to_string(kCenterRegression) + ", H, W] matching the logits, got " +
                (regression.defined() ? c10::str(regression.sizes()) : std::string("undefined")));
  const at::Tensor flat_regression = regression.detach().reshape({kCenterRegression, -1});
  return decode_centers(
      logits, [&](const at::Tensor& cells) { return flat_regression.index_select(1, cells.to(flat_regression.device())).t(); }, grid, top_k, min_score);
}

std::vector<Detection> decode_centers(const at::Tensor& logits, const std::function<at::Tensor(const at::Tensor&)>& regression_at, const BevGrid& grid,
                                      int top_k, double min_score) {
  grid.validate();
  if (!logits.defined() || logits.dim() != 3 || logits.size(1) != grid.rows() || logits.size(2) != grid.cols())
    throw Error("center decoding needs logits [C, " + std::to_string(grid.rows()) + ", " + std::to_string(grid.cols()) + "], got " +
                (logits.defined() ? c10::str(logits.sizes()) : std::string("undefined")));
  if (top_k < 1) throw UsageError("center decoding top_k must be >= 1, got " + std::to_string(top_k));
  at::NoGradGuard no_grad;
  const at::Tensor score = at::sigmoid(logits.detach());
  // A peak is its 3 x 3 neighbourhood's maximum (CenterNet's max-pool NMS).
  const at::Tensor pooled = at::max_pool2d(score.unsqueeze(0), {3, 3}, {1, 1}, {1, 1}).squeeze(0);
  const at::Tensor peaks = score * score.eq(pooled).to(score.options());
  const std::int64_t k = std::min<std::int64_t>(top_k, peaks.numel());
  const auto [values, flat] = at::topk(peaks.reshape({-1}), k);
  const std::int64_t plane = logits.size(1) * logits.size(2), cols = logits.size(2);
  const at::Tensor cell = flat.remainder(plane);
  const at::Tensor rows = regression_at(cell);
  if (!rows.defined() || rows.dim() != 2 || rows.size(0) != k || rows.size(1) != kCenterRegression)
    throw Error("center decoding: the regression for " + std::to_string(k) + " peaks must be [" + std::to_string(k) + ", " +
                std::to_string(kCenterRegression) + "], got " + (rows.defined() ? c10::str(rows.sizes()) : std::string("undefined")));
  const at::Tensor reg = rows.detach().to(at::kDouble).cpu().contiguous();
  const at::Tensor host_values = values.to(at::kDouble).cpu().contiguous();
  const at::Tensor host_flat = flat.cpu().contiguous();
  const double* v = host_values.data_ptr<double>();
  const std::int64_t* f = host_flat.data_ptr<std::int64_t>();
  const double* r = reg.data_ptr<double>();
  std::vector<Detection> out;
  for (std::int64_t i = 0; i < k; ++i) {
    if (!(v[i] > min_score)) break;  // topk is sorted
    const std::int64_t c = f[i] / plane, rc = f[i] % plane, row = rc / cols, col = rc % cols;
    const double* x = r + i * kCenterRegression;
    Detection d;
    d.cls = static_cast<int>(c);
    d.score = v[i];
    d.box.cx = grid.x_min + (static_cast<double>(row) + x[0]) * grid.cell;
    d.box.cy = grid.y_min + (static_cast<double>(col) + x[1]) * grid.cell;
    d.box.cz = x[2];
    d.box.l = std::exp(x[3]);
    d.box.w = std::exp(x[4]);
    d.box.h = std::exp(x[5]);
    d.box.yaw = std::atan2(x[6], x[7]);
    out.push_back(d);
  }
  return out;
}

}  // namespace psa::trainer::det
