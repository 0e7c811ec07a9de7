#include "psa/preprocess/boxes/bev_alignment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <unordered_map>

#include <Eigen/Eigenvalues>

namespace psa::preprocess {
namespace {

std::uint64_t cell_key(std::int64_t ix, std::int64_t iy) {
  return (static_cast<std::uint64_t>(ix) << 32) ^ static_cast<std::uint32_t>(iy);
}

// The mean of each occupied cell, in increasing (ix, iy) order; the points are summed in sorted order, so the
// result does not depend on the order they came in, to the last bit.
std::vector<Eigen::Vector2d> cell_means(std::vector<Eigen::Vector2d> points, double cell) {
  std::sort(points.begin(), points.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  std::map<std::pair<std::int64_t, std::int64_t>, std::pair<Eigen::Vector2d, int>> cells;
  for (const Eigen::Vector2d& p : points) {
    auto& [sum, count] = cells[{static_cast<std::int64_t>(std::floor(p.x() / cell)), static_cast<std::int64_t>(std::floor(p.y() / cell))}];
    if (count == 0) sum.setZero();
    sum += p;
    ++count;
  }
  std::vector<Eigen::Vector2d> out;
  out.reserve(cells.size());
  for (const auto& [key, value] : cells) out.push_back(value.first / value.second);
  return out;
}

// Lookups in a fixed point set: the nearest point within a gate, and every point within that distance, through a
// hash grid of gate-sized buckets.
class GatedGrid {
 public:
  GatedGrid(const std::vector<Eigen::Vector2d>& points, double gate) : points_(points), gate_(gate) {
    for (std::size_t i = 0; i < points.size(); ++i) buckets_[key(points[i])].push_back(static_cast<std::uint32_t>(i));
  }
  // The index of the nearest point within the gate, or -1.
  std::int64_t nearest(const Eigen::Vector2d& q) const {
    std::int64_t best = -1;
    double best_d2 = gate_ * gate_;
    for_each_near(q, [&](std::uint32_t i, double d2) {
      if (d2 < best_d2) best_d2 = d2, best = i;
    });
    return best;
  }
  // body(index, squared distance) for every point within the gate, in a fixed order.
  template <class Body>
  void for_each_near(const Eigen::Vector2d& q, Body&& body) const {
    const std::int64_t bx = bucket(q.x()), by = bucket(q.y());
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        const auto it = buckets_.find(cell_key(bx + dx, by + dy));
        if (it == buckets_.end()) continue;
        for (const std::uint32_t i : it->second) {
          const double d2 = (points_[i] - q).squaredNorm();
          if (d2 < gate_ * gate_) body(i, d2);
        }
      }
  }

 private:
  std::int64_t bucket(double v) const { return static_cast<std::int64_t>(std::floor(v / gate_)); }
  std::uint64_t key(const Eigen::Vector2d& p) const { return cell_key(bucket(p.x()), bucket(p.y())); }
  const std::vector<Eigen::Vector2d>& points_;
  double gate_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> buckets_;
};

// The weight each fixed point gives a residual: the outer product of its outline's normal where the points around
// it lie on a line (so sliding along a face costs nothing and the sampling of the face cannot hold the estimate),
// the identity where they form a blob or are too few to tell.
std::vector<Eigen::Matrix2d> residual_weights(const std::vector<Eigen::Vector2d>& points, double radius) {
  const GatedGrid grid(points, radius);
  std::vector<Eigen::Matrix2d> out(points.size(), Eigen::Matrix2d::Identity());
  for (std::size_t i = 0; i < points.size(); ++i) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    std::vector<std::uint32_t> near;
    grid.for_each_near(points[i], [&](std::uint32_t j, double) { near.push_back(j), mean += points[j]; });
    if (near.size() < 3) continue;
    mean /= static_cast<double>(near.size());
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const std::uint32_t j : near) cov += (points[j] - mean) * (points[j] - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    if (eig.eigenvalues()(0) > 0.1 * eig.eigenvalues()(1)) continue;  // not a line
    const Eigen::Vector2d normal = eig.eigenvectors().col(0);
    out[i] = normal * normal.transpose();
  }
  return out;
}

}  // namespace

struct BevAligner::Prepared {
  BevAlignmentParams params;
  std::vector<Eigen::Vector2d> target;       // the fixed side's cell means
  std::vector<Eigen::Matrix2d> weight;       // per target cell
  std::vector<std::unique_ptr<GatedGrid>> grids;  // per gate, over target (which never moves: it is held here)
};

BevAligner::BevAligner(const std::vector<Eigen::Vector2d>& fixed, const BevAlignmentParams& params)
    : prepared_(std::make_unique<Prepared>()) {
  Prepared& p = *prepared_;
  p.params = params;
  if (fixed.empty()) return;
  p.target = cell_means(fixed, params.cell);
  p.weight = residual_weights(p.target, 3 * params.cell);
  for (const double gate : params.gates) p.grids.push_back(std::make_unique<GatedGrid>(p.target, gate));
}

BevAligner::~BevAligner() = default;
BevAligner::BevAligner(BevAligner&&) noexcept = default;
BevAligner& BevAligner::operator=(BevAligner&&) noexcept = default;

Eigen::Vector2d BevAligner::align(const std::vector<Eigen::Vector2d>& moving, const Eigen::Vector2d& initial) const {
  const Prepared& p = *prepared_;
  if (p.target.empty() || moving.empty() || p.grids.empty()) return initial;
  const std::vector<Eigen::Vector2d> source = cell_means(moving, p.params.cell);
  Eigen::Vector2d d = initial;
  std::size_t matched = 0;
  for (const auto& grid : p.grids) {
    for (int pass = 0; pass < p.params.passes_per_gate; ++pass) {
      // Point-to-line where the outline is a line: minimise sum |W_i^(1/2) ((p_i - d - step) - f_i)|^2 over step.
      Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
      Eigen::Vector2d b = Eigen::Vector2d::Zero();
      matched = 0;
      for (const Eigen::Vector2d& q : source) {
        const std::int64_t f = grid->nearest(q - d);
        if (f < 0) continue;
        const Eigen::Matrix2d& w = p.weight[static_cast<std::size_t>(f)];
        a += w;
        b += w * ((q - d) - p.target[static_cast<std::size_t>(f)]);
        ++matched;
      }
      if (matched == 0) break;
      // A small ridge keeps a direction no normal constrains (a single straight face) where it is.
      const Eigen::Vector2d step = (a + 1e-6 * (a.trace() + 1e-12) * Eigen::Matrix2d::Identity()).ldlt().solve(b);
      d += step;
      if (step.norm() < 1e-4) break;
    }
  }
  const bool enough = matched >= static_cast<std::size_t>(p.params.min_matches) &&
                      static_cast<double>(matched) >= p.params.min_matched_share * static_cast<double>(source.size());
  return enough && (d - initial).norm() <= p.params.max_shift ? d : initial;
}

Eigen::Vector2d align_translation_2d(const std::vector<Eigen::Vector2d>& fixed, const std::vector<Eigen::Vector2d>& moving,
                                     const Eigen::Vector2d& initial, const BevAlignmentParams& params) {
  return BevAligner(fixed, params).align(moving, initial);
}

}  // namespace psa::preprocess
