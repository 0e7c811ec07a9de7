#include "psa/preprocess/boxes/lshape_fit.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/convex_hull_2.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>
#include <vector>

#include "psa/common/error.hpp"

namespace psa::preprocess {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point2 = Kernel::Point_2;

// Eight floats per block: two SSE registers on plain x86-64, one AVX register where enabled. GCC and Clang
// vector extensions keep the kernel portable C++ while making the data parallelism explicit.
constexpr int kLanes = 8;
typedef float Block __attribute__((vector_size(kLanes * sizeof(float))));

// Best-first branch and bound starts from blocks of this many grid angles (speed only; any size gives the
// same answer). 16 at the reference's 0.1 degree step: 1.6 degree blocks, 57 of them over 0-90 degrees.
constexpr int kTopBlock = 16;

inline float lane_sum(const Block& v) {
  float s = 0;
  for (int l = 0; l < kLanes; ++l) s += v[l];
  return s;
}

struct Extremes {
  float pmin, pmax, qmin, qmax;
};

// Extremes of p = x c + y s and q = y c - x s; the same expressions as the block kernels, so the extreme
// point's own distance to its edge comes out exactly 0.
Extremes extremes_of(const float* x, const float* y, std::size_t n, float c, float s) {
  Extremes e{std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
             std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()};
  for (std::size_t i = 0; i < n; ++i) {
    const float p = x[i] * c + y[i] * s;
    const float q = y[i] * c - x[i] * s;
    e.pmin = std::min(e.pmin, p);
    e.pmax = std::max(e.pmax, p);
    e.qmin = std::min(e.qmin, q);
    e.qmax = std::max(e.qmax, q);
  }
  return e;
}

}  // namespace

std::string criterion_name(LShapeCriterion c) {
  switch (c) {
    case LShapeCriterion::area: return "area";
    case LShapeCriterion::closeness: return "closeness";
    case LShapeCriterion::variance: return "variance";
  }
  return "?";
}

LShapeCriterion parse_criterion(const std::string& name) {
  if (name == "area") return LShapeCriterion::area;
  if (name == "closeness") return LShapeCriterion::closeness;
  if (name == "variance") return LShapeCriterion::variance;
  throw UsageError("unknown L-shape criterion '" + name + "' (valid: area, closeness, variance)");
}

void LShapeParams::validate() const {
  if (!(angle_step_deg > 0) || !(angle_step_deg <= 90) || !std::isfinite(angle_step_deg))
    throw UsageError("L-shape angle_step_deg " + std::to_string(angle_step_deg) + " must be in (0, 90]");
  if (!(d0 > 0) || !std::isfinite(d0))
    throw UsageError("L-shape d0 " + std::to_string(d0) + " m must be finite and > 0");
}

struct LShapeFitter::Impl {
  LShapeParams params;
  double step_rad = 0;
  std::vector<float> cos_f, sin_f;  // per grid angle, as the kernels use them

  // Scratch for one fit: centred coordinates in blocks (the last one padded with copies of point 0), each
  // point's radius about the centre, and the hull vertices.
  std::size_t n = 0;
  std::vector<float> xs, ys;          // centred, unpadded (extremes over all points)
  std::vector<Block> bx, by, br;      // centred, padded
  Block tail_mask{};                  // 1 for real points of the last block, 0 for padding
  std::vector<float> hx, hy;          // hull vertices, centred
  float radius = 0;                   // largest point radius about the centre (R)
  int evaluations = 0;

  explicit Impl(const LShapeParams& p) : params(p) {
    params.validate();
    step_rad = params.angle_step_deg * std::numbers::pi / 180.0;
    // 0 .. 90 degrees inclusive, like the reference's arange(0, 90 + step, step).
    const int count = static_cast<int>(std::floor(90.0 / params.angle_step_deg + 1e-9)) + 1;
    cos_f.resize(count);
    sin_f.resize(count);
    for (int k = 0; k < count; ++k) {
      cos_f[k] = static_cast<float>(std::cos(k * step_rad));
      sin_f[k] = static_cast<float>(std::sin(k * step_rad));
    }
  }

  int grid() const { return static_cast<int>(cos_f.size()); }

  void load(std::span<const float> x, std::span<const float> y, double cx, double cy) {
    n = x.size();
    xs.resize(n);
    ys.resize(n);
    float r2max = 0;
    for (std::size_t i = 0; i < n; ++i) {
      xs[i] = static_cast<float>(x[i] - cx);
      ys[i] = static_cast<float>(y[i] - cy);
      r2max = std::max(r2max, xs[i] * xs[i] + ys[i] * ys[i]);
    }
    // Slightly inflated so the float square root cannot make the bound's Lipschitz constant too small.
    radius = std::sqrt(r2max) * (1 + 1e-6f);
    const std::size_t nb = (n + kLanes - 1) / kLanes;
    bx.assign(nb, Block{});
    by.assign(nb, Block{});
    br.assign(nb, Block{});
    for (std::size_t i = 0; i < nb * kLanes; ++i) {
      const std::size_t src = i < n ? i : 0;
      bx[i / kLanes][i % kLanes] = xs[src];
      by[i / kLanes][i % kLanes] = ys[src];
      br[i / kLanes][i % kLanes] = std::sqrt(xs[src] * xs[src] + ys[src] * ys[src]) * (1 + 1e-6f);
    }
    for (int l = 0; l < kLanes; ++l) tail_mask[l] = (nb - 1) * kLanes + l < n ? 1.f : 0.f;
  }

  // Returns the number of distinct hull vertices (1 or 2 mean degenerate input).
  std::size_t compute_hull() {
    std::vector<Point2> pts;
    pts.reserve(n);
    for (std::size_t i = 0; i < n; ++i) pts.emplace_back(xs[i], ys[i]);
    std::vector<Point2> hull;
    CGAL::convex_hull_2(pts.begin(), pts.end(), std::back_inserter(hull));
    hx.resize(hull.size());
    hy.resize(hull.size());
    for (std::size_t i = 0; i < hull.size(); ++i) {
      // The hull points are input points, so these conversions are exact.
      hx[i] = static_cast<float>(hull[i].x());
      hy[i] = static_cast<float>(hull[i].y());
    }
    return hull.size();
  }

  Extremes extremes(int k, bool all_points) const {
    return all_points ? extremes_of(xs.data(), ys.data(), n, cos_f[k], sin_f[k])
                      : extremes_of(hx.data(), hy.data(), hx.size(), cos_f[k], sin_f[k]);
  }

  // Closeness score at grid angle k and an upper bound of the score over every angle within `delta` rad.
  void closeness(int k, double delta, bool all_points, double& score, double& bound) const {
    const float c = cos_f[k], s = sin_f[k];
    const Extremes e = extremes(k, all_points);
    const Block d0 = Block{} + static_cast<float>(params.d0);
    const float slope = static_cast<float>(delta);
    // Float rounding of the distances (a few ulp of values up to R) and of the angle tables.
    const float margin = 1e-5f * radius + 1e-7f;
    Block acc{}, bacc{};
    const std::size_t nb = bx.size();
    for (std::size_t b = 0; b < nb; ++b) {
      const Block p = bx[b] * c + by[b] * s;
      const Block q = by[b] * c - bx[b] * s;
      const Block dp1 = p - e.pmin, dp2 = e.pmax - p, dq1 = q - e.qmin, dq2 = e.qmax - q;
      const Block dp = dp1 < dp2 ? dp1 : dp2;
      const Block dq = dq1 < dq2 ? dq1 : dq2;
      const Block d = dp < dq ? dp : dq;
      Block t = 1.f / (d > d0 ? d : d0);
      const Block db = d - (br[b] + radius) * slope - margin;
      Block bt = 1.f / (db > d0 ? db : d0);
      if (b + 1 == nb) {
        t *= tail_mask;
        bt *= tail_mask;
      }
      acc += t;
      bacc += bt;
    }
    score = lane_sum(acc);
    bound = lane_sum(bacc);
  }

  double variance(int k, bool all_points) const {
    const float c = cos_f[k], s = sin_f[k];
    const Extremes e = extremes(k, all_points);
    Block n1{}, s1{}, ss1{}, n2{}, s2{}, ss2{};
    const Block one = Block{} + 1.f, zero{};
    const std::size_t nb = bx.size();
    for (std::size_t b = 0; b < nb; ++b) {
      const Block p = bx[b] * c + by[b] * s;
      const Block q = by[b] * c - bx[b] * s;
      const Block dp1 = p - e.pmin, dp2 = e.pmax - p, dq1 = q - e.qmin, dq2 = e.qmax - q;
      const Block dp = dp1 < dp2 ? dp1 : dp2;
      const Block dq = dq1 < dq2 ? dq1 : dq2;
      // Points equally near both edges belong to neither set (the reference's strict comparisons).
      Block m1 = dp < dq ? one : zero, m2 = dq < dp ? one : zero;
      if (b + 1 == nb) {
        m1 *= tail_mask;
        m2 *= tail_mask;
      }
      n1 += m1;
      s1 += m1 * dp;
      ss1 += m1 * dp * dp;
      n2 += m2;
      s2 += m2 * dq;
      ss2 += m2 * dq * dq;
    }
    auto var = [](double cnt, double sum, double sumsq) {
      if (cnt <= 0) return 0.0;
      const double mean = sum / cnt;
      return sumsq / cnt - mean * mean;
    };
    return -var(lane_sum(n1), lane_sum(s1), lane_sum(ss1)) - var(lane_sum(n2), lane_sum(s2), lane_sum(ss2));
  }

  double area(int k, bool all_points) const {
    const Extremes e = extremes(k, all_points);
    return -static_cast<double>(e.pmax - e.pmin) * static_cast<double>(e.qmax - e.qmin);
  }

  double score(int k, bool all_points) {
    ++evaluations;
    switch (params.criterion) {
      case LShapeCriterion::area: return area(k, all_points);
      case LShapeCriterion::variance: return variance(k, all_points);
      case LShapeCriterion::closeness: {
        double s = 0, b = 0;
        closeness(k, 0.0, all_points, s, b);
        return s;
      }
    }
    return 0;
  }

  // Best (score, index) with the lowest index among equal scores.
  static void keep_best(double s, int k, double& best, int& best_k) {
    if (s > best || (s == best && k < best_k)) {
      best = s;
      best_k = k;
    }
  }

  void search_all(bool all_points, double& best, int& best_k) {
    for (int k = 0; k < grid(); ++k) keep_best(score(k, all_points), k, best, best_k);
  }

  void search_branch_and_bound(double& best, int& best_k) {
    struct Node {
      double bound;
      int lo, hi, centre;
    };
    auto lower_priority = [](const Node& a, const Node& b) {
      return a.bound < b.bound || (a.bound == b.bound && a.lo > b.lo);
    };
    std::priority_queue<Node, std::vector<Node>, decltype(lower_priority)> open(lower_priority);
    auto visit = [&](int lo, int hi) {
      const int c = lo + (hi - lo) / 2;
      const double delta = std::max(c - lo, hi - c) * step_rad;
      double s = 0, b = 0;
      ++evaluations;
      closeness(c, delta, false, s, b);
      keep_best(s, c, best, best_k);
      if (lo < hi) open.push({b, lo, hi, c});
    };
    for (int lo = 0; lo < grid(); lo += kTopBlock) visit(lo, std::min(lo + kTopBlock, grid()) - 1);
    while (!open.empty()) {
      const Node node = open.top();
      open.pop();
      // Every angle of this block scores at most `bound`; strictly below the best cannot win or tie.
      if (node.bound < best) break;
      if (node.centre > node.lo) visit(node.lo, node.centre - 1);
      if (node.centre < node.hi) visit(node.centre + 1, node.hi);
    }
  }
};

LShapeFitter::LShapeFitter(const LShapeParams& params) : impl_(std::make_unique<Impl>(params)) {}
LShapeFitter::~LShapeFitter() = default;
LShapeFitter::LShapeFitter(LShapeFitter&&) noexcept = default;
LShapeFitter& LShapeFitter::operator=(LShapeFitter&&) noexcept = default;

const LShapeParams& LShapeFitter::params() const { return impl_->params; }
int LShapeFitter::grid_size() const { return impl_->grid(); }

namespace {
void check_input(std::span<const float> x, std::span<const float> y) {
  if (x.size() != y.size())
    throw Error("L-shape fit: x has " + std::to_string(x.size()) + " entries, y has " + std::to_string(y.size()));
  if (x.empty()) throw Error("L-shape fit: no points");
  for (std::size_t i = 0; i < x.size(); ++i)
    if (!std::isfinite(x[i]) || !std::isfinite(y[i]))
      throw Error("L-shape fit: point " + std::to_string(i) + " has a non-finite coordinate");
}

// Midpoint of the axis-aligned bounds: keeps the largest radius (the bound's Lipschitz constant) small.
void bounds_centre(std::span<const float> x, std::span<const float> y, double& cx, double& cy) {
  const auto [xmin, xmax] = std::minmax_element(x.begin(), x.end());
  const auto [ymin, ymax] = std::minmax_element(y.begin(), y.end());
  cx = 0.5 * (static_cast<double>(*xmin) + *xmax);
  cy = 0.5 * (static_cast<double>(*ymin) + *ymax);
}
}  // namespace

LShapeResult LShapeFitter::fit(std::span<const float> x, std::span<const float> y) {
  check_input(x, y);
  Impl& m = *impl_;
  double cx = 0, cy = 0;
  bounds_centre(x, y, cx, cy);
  m.load(x, y, cx, cy);
  m.evaluations = 0;
  LShapeResult out;
  const std::size_t hull_size = m.compute_hull();
  if (hull_size <= 2) {
    out.degenerate = true;
    out.angle_index = -1;
    const double angle = hull_size == 2 ? std::atan2(static_cast<double>(m.hy[1]) - m.hy[0],
                                                     static_cast<double>(m.hx[1]) - m.hx[0])
                                        : 0.0;
    out.rect = enclosing_rectangle(x, y, angle);
    return out;
  }
  double best = -std::numeric_limits<double>::infinity();
  int best_k = std::numeric_limits<int>::max();
  if (m.params.exhaustive) {
    m.search_all(true, best, best_k);
  } else if (m.params.criterion == LShapeCriterion::closeness) {
    m.search_branch_and_bound(best, best_k);
  } else {
    m.search_all(false, best, best_k);
  }
  out.angle_index = best_k;
  out.score = best;
  out.evaluations = m.evaluations;
  out.rect = enclosing_rectangle(x, y, best_k * m.step_rad);
  return out;
}

double LShapeFitter::score_at(std::span<const float> x, std::span<const float> y, int index) {
  check_input(x, y);
  if (index < 0 || index >= grid_size())
    throw Error("L-shape score_at: index " + std::to_string(index) + " outside the grid of " +
                std::to_string(grid_size()) + " angles");
  double cx = 0, cy = 0;
  bounds_centre(x, y, cx, cy);
  impl_->load(x, y, cx, cy);
  return impl_->score(index, true);
}

LShapeResult fit_lshape(std::span<const float> x, std::span<const float> y, const LShapeParams& params) {
  LShapeFitter fitter(params);
  return fitter.fit(x, y);
}

}  // namespace psa::preprocess
