#include "psa/preprocess/boxes/lshape_fit.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numbers>
#include <queue>
#include <vector>

#include "psa/common/error.hpp"

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

namespace psa::preprocess {
namespace {

// Four floats per block (one SSE register; GCC scalarises wider generic vectors without AVX), two blocks per
// loop step. GCC and Clang vector extensions keep the kernels portable C++ while making the data parallelism
// explicit.
constexpr int kLanes = 4;
constexpr int kStride = 2 * kLanes;  // points per loop step; the point arrays are padded to a multiple
typedef float Block __attribute__((vector_size(kLanes * sizeof(float))));

// Best-first branch and bound starts from blocks of this many grid angles (speed only; any size gives the
// same answer). Measured on SemanticKITTI 00/000000 at the 0.1 degree step: 16 -> 68 angles scored per
// cluster, 32 -> 43, 64 -> 33, 128 -> 30, 256 -> 30, 1024 -> 33.
constexpr int kTopBlock = 128;

inline Block vmin(Block a, Block b) { return a < b ? a : b; }
inline Block vmax(Block a, Block b) { return a > b ? a : b; }
inline Block vabs(Block a) { return a < 0.f ? -a : a; }
inline Block splat(float v) { return Block{} + v; }

// At least 1 / v (v > 0), for bounds: the SSE reciprocal estimate (relative error <= 1.5 * 2^-12) raised by
// 2^-10 is several times cheaper than a division; elsewhere the division itself.
inline Block reciprocal_upper(Block v) {
#if defined(__SSE__)
  return _mm_rcp_ps(v) * (1.f + 1.f / 1024);
#else
  return 1.f / v;
#endif
}

inline float lane_sum(Block v) {
  float s = 0;
  for (int l = 0; l < kLanes; ++l) s += v[l];
  return s;
}

// The rectangle edges at one orientation: positions along e1 (p) and e2 (q), plus the other coordinate of
// the point that defines each edge (its lever arm when the orientation turns; see the closeness bound).
struct Extremes {
  float pmin, pmax, qmin, qmax;
  float q_at_pmin, q_at_pmax, p_at_qmin, p_at_qmax;
};

// p = x c + y s and q = y c - x s: the same expressions as the block kernels, so the point that defines an
// edge comes out at distance exactly 0 from it.
Extremes extremes_of(const float* x, const float* y, std::size_t n, float c, float s) {
  constexpr float inf = std::numeric_limits<float>::infinity();
  Extremes e{inf, -inf, inf, -inf, 0, 0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    const float p = x[i] * c + y[i] * s;
    const float q = y[i] * c - x[i] * s;
    if (p < e.pmin) {
      e.pmin = p;
      e.q_at_pmin = q;
    }
    if (p > e.pmax) {
      e.pmax = p;
      e.q_at_pmax = q;
    }
    if (q < e.qmin) {
      e.qmin = q;
      e.p_at_qmin = p;
    }
    if (q > e.qmax) {
      e.qmax = q;
      e.p_at_qmax = p;
    }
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

std::string tie_break_name(LShapeTieBreak t) { return t == LShapeTieBreak::first ? "first" : "min-area"; }

LShapeTieBreak parse_tie_break(const std::string& name) {
  if (name == "first") return LShapeTieBreak::first;
  if (name == "min-area") return LShapeTieBreak::min_area;
  throw UsageError("unknown L-shape tie break '" + name + "' (valid: min-area, first)");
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

  // Scratch for one fit.
  std::size_t n = 0;
  float centre_x = 0, centre_y = 0;  // midpoint of the points' bounds; coordinates below are relative to it
  std::vector<float> xs, ys;   // coordinates, padded to a multiple of kStride with copies of point 0
  std::vector<Block> bx, by;   // the same in blocks
  Block mask_a{}, mask_b{};    // 1 for real points, 0 for padding, in the last two blocks
  std::vector<float> hx, hy;   // convex hull vertices, same coordinates
  float radius = 0;            // largest distance of a point from the centre, m (scale of rounding errors)
  int evaluations = 0;
  struct Pt {
    float x, y;
  };
  std::vector<std::uint32_t> candidates;  // hull construction scratch
  std::vector<Pt> pts, hull;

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

  // Copies the points about the midpoint of their bounds (which keeps the largest radius, and with it the
  // rounding margins, small) into the block layout. Returns false if a coordinate is NaN or infinite.
  bool load(std::span<const float> x, std::span<const float> y) {
    n = x.size();
    constexpr float inf = std::numeric_limits<float>::infinity();
    Block xmin = splat(inf), xmax = splat(-inf), ymin = splat(inf), ymax = splat(-inf), poison{};
    std::size_t i = 0;
    for (; i + kLanes <= n; i += kLanes) {
      Block bxv, byv;
      std::memcpy(&bxv, x.data() + i, sizeof bxv);
      std::memcpy(&byv, y.data() + i, sizeof byv);
      xmin = vmin(xmin, bxv), xmax = vmax(xmax, bxv), ymin = vmin(ymin, byv), ymax = vmax(ymax, byv);
      poison += (bxv - bxv) + (byv - byv);  // NaN as soon as one coordinate is NaN or infinite
    }
    float x0 = inf, x1 = -inf, y0 = inf, y1 = -inf, tail_poison = 0;
    for (; i < n; ++i) {
      x0 = std::min(x0, x[i]), x1 = std::max(x1, x[i]), y0 = std::min(y0, y[i]), y1 = std::max(y1, y[i]);
      tail_poison += (x[i] - x[i]) + (y[i] - y[i]);
    }
    for (int l = 0; l < kLanes; ++l) {
      x0 = std::min(x0, xmin[l]), x1 = std::max(x1, xmax[l]), y0 = std::min(y0, ymin[l]), y1 = std::max(y1, ymax[l]);
    }
    if (std::isnan(lane_sum(poison) + tail_poison)) return false;
    centre_x = static_cast<float>(0.5 * (static_cast<double>(x0) + x1));
    centre_y = static_cast<float>(0.5 * (static_cast<double>(y0) + y1));

    const std::size_t padded = (n + kStride - 1) / kStride * kStride;
    xs.resize(padded);
    ys.resize(padded);
    for (std::size_t k = 0; k < n; ++k) {
      xs[k] = x[k] - centre_x;
      ys[k] = y[k] - centre_y;
    }
    for (std::size_t k = n; k < padded; ++k) xs[k] = xs[0], ys[k] = ys[0];
    bx.resize(padded / kLanes);
    by.resize(padded / kLanes);
    std::memcpy(bx.data(), xs.data(), padded * sizeof(float));
    std::memcpy(by.data(), ys.data(), padded * sizeof(float));
    float r2max = 0;
    for (std::size_t k = 0; k < n; ++k) r2max = std::max(r2max, xs[k] * xs[k] + ys[k] * ys[k]);
    radius = std::sqrt(r2max);
    for (int l = 0; l < kLanes; ++l) {
      mask_a[l] = padded - kStride + l < n ? 1.f : 0.f;
      mask_b[l] = padded - kLanes + l < n ? 1.f : 0.f;
    }
    return true;
  }

  float px(std::size_t i) const { return xs[i]; }
  float py(std::size_t i) const { return ys[i]; }

  // Convex hull vertices into hx/hy (counter-clockwise, collinear points dropped); returns their number
  // (1 or 2: all points on one line). Akl-Toussaint first: points strictly inside the octagon of the extreme
  // points in x, y, x + y and x - y cannot be hull vertices, and dropping them (most of a cluster) is much
  // cheaper than sorting them. Then Andrew's monotone chain on what is left, with the orientation computed
  // in double from the float coordinates.
  std::size_t compute_hull() {
    // Per direction (CCW: x, x+y, y, y-x, -x, -x-y, -y, x-y) the largest value and the lowest index having it.
    typedef int IntBlock __attribute__((vector_size(kLanes * sizeof(int))));
    Block best[8];
    IntBlock arg[8];
    for (int k = 0; k < 8; ++k) best[k] = splat(-std::numeric_limits<float>::infinity()), arg[k] = IntBlock{};
    IntBlock idx{};
    for (int l = 0; l < kLanes; ++l) idx[l] = l;
    const std::size_t nb = bx.size();
    for (std::size_t b = 0; b < nb; ++b, idx += kLanes) {
      const Block x = bx[b], y = by[b];
      const Block v[8] = {x, x + y, y, y - x, -x, -x - y, -y, x - y};
      for (int k = 0; k < 8; ++k) {
        const IntBlock m = v[k] > best[k];
        best[k] = m ? v[k] : best[k];
        arg[k] = m ? idx : arg[k];
      }
    }
    std::size_t ext[8];
    for (int k = 0; k < 8; ++k) {
      float bv = best[k][0];
      int bi = arg[k][0];
      for (int l = 1; l < kLanes; ++l)
        if (best[k][l] > bv || (best[k][l] == bv && arg[k][l] < bi)) bv = best[k][l], bi = arg[k][l];
      ext[k] = static_cast<std::size_t>(bi) < n ? static_cast<std::size_t>(bi) : 0;
    }
    float ax[8], ay[8], ex[8], ey[8];
    int ne = 0;
    for (int k = 0; k < 8; ++k) {
      const std::size_t a = ext[k], c = ext[(k + 1) % 8];
      if (px(a) == px(c) && py(a) == py(c)) continue;
      ax[ne] = px(a), ay[ne] = py(a), ex[ne] = px(c) - px(a), ey[ne] = py(c) - py(a);
      ++ne;
    }
    candidates.clear();
    if (ne < 3) {
      for (std::size_t i = 0; i < n; ++i) candidates.push_back(static_cast<std::uint32_t>(i));
    } else {
      // Inside by more than this (cross-product units, m^2) stays inside despite float rounding.
      const float margin = 1e-4f * (radius * radius + 1e-6f);
      for (std::size_t b = 0; b < nb; ++b) {
        IntBlock inside = IntBlock{} - 1;
        for (int k = 0; k < ne; ++k) inside &= ex[k] * (by[b] - ay[k]) - ey[k] * (bx[b] - ax[k]) > margin;
        for (int l = 0; l < kLanes; ++l)
          if (!inside[l] && b * kLanes + l < n) candidates.push_back(static_cast<std::uint32_t>(b * kLanes + l));
      }
    }
    pts.resize(candidates.size());
    for (std::size_t i = 0; i < candidates.size(); ++i) pts[i] = {px(candidates[i]), py(candidates[i])};
    std::sort(pts.begin(), pts.end(), [](const Pt& a, const Pt& c) { return a.x < c.x || (a.x == c.x && a.y < c.y); });
    pts.erase(std::unique(pts.begin(), pts.end(), [](const Pt& a, const Pt& c) { return a.x == c.x && a.y == c.y; }),
              pts.end());
    hull.clear();
    if (pts.size() <= 2) {
      hull = pts;
    } else {
      // Differences of the float coordinates are exact in double, so only the final products round.
      auto cross = [](const Pt& o, const Pt& a, const Pt& c) {
        return (static_cast<double>(a.x) - o.x) * (static_cast<double>(c.y) - o.y) -
               (static_cast<double>(a.y) - o.y) * (static_cast<double>(c.x) - o.x);
      };
      hull.resize(2 * pts.size());
      std::size_t k = 0;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
      }
      for (std::size_t i = pts.size() - 1, lower = k + 1; i-- > 0;) {
        while (k >= lower && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
        hull[k++] = pts[i];
      }
      hull.resize(k - 1);
    }
    hx.resize(hull.size());
    hy.resize(hull.size());
    for (std::size_t i = 0; i < hull.size(); ++i) hx[i] = hull[i].x, hy[i] = hull[i].y;
    return hull.size();
  }

  Extremes extremes(int k, bool all_points) const {
    return all_points ? extremes_of(xs.data(), ys.data(), n, cos_f[k], sin_f[k])
                      : extremes_of(hx.data(), hy.data(), hx.size(), cos_f[k], sin_f[k]);
  }

  // Closeness score at grid angle k; with kBound also an upper bound of the score at every angle within
  // `delta` rad of it. Bound: the edge at pmin is defined by some point j at angle k; at an angle k + t the
  // edge is at most at p_j(t), and p_i(t) - p_j(t) = (p_i - p_j) cos t + (q_i - q_j) sin t, so point i's
  // distance to that edge is at least d_i cos(delta) - |q_i - q_j| sin(delta); likewise for the other three
  // edges. `margin` covers float rounding (a few ulp of coordinates up to the radius).
  template <bool kBound>
  void closeness(int k, double delta, bool all_points, double& score, double& bound) const {
    const float c = cos_f[k], s = sin_f[k];
    const Extremes e = extremes(k, all_points);
    const Block d0 = splat(static_cast<float>(params.d0));
    // d cos(delta) - l sin(delta) = cos(delta) (d - l tan(delta)); rounded so the bound only loosens (a
    // negative value clamps to d0 whatever the cosine's rounding).
    const float cos_d = static_cast<float>(std::cos(delta)) * (1 - 1e-6f);
    const float tan_d = static_cast<float>(std::tan(delta)) * (1 + 1e-6f);
    const float margin = 1e-5f * radius + 1e-7f;
    // One accumulator per sum, fed once per pair of blocks: fewer live registers, so nothing spills into a
    // store-to-load chain.
    auto terms = [&](Block x, Block y, Block& t, Block& bt) {
      const Block p = x * c + y * s;
      const Block q = y * c - x * s;
      const Block d1 = p - e.pmin, d2 = e.pmax - p, d3 = q - e.qmin, d4 = e.qmax - q;
      t = 1.f / vmax(vmin(vmin(d1, d2), vmin(d3, d4)), d0);
      if constexpr (kBound) {
        const Block l1 = d1 - vabs(q - e.q_at_pmin) * tan_d;
        const Block l2 = d2 - vabs(q - e.q_at_pmax) * tan_d;
        const Block l3 = d3 - vabs(p - e.p_at_qmin) * tan_d;
        const Block l4 = d4 - vabs(p - e.p_at_qmax) * tan_d;
        const Block lower = vmin(vmin(l1, l2), vmin(l3, l4)) * cos_d - margin;
        bt = reciprocal_upper(vmax(lower, d0));
      }
    };
    Block acc{}, bacc{}, ta, tb, bta{}, btb{};
    const std::size_t nb = bx.size();
    for (std::size_t b = 0; b + 2 < nb; b += 2) {
      terms(bx[b], by[b], ta, bta);
      terms(bx[b + 1], by[b + 1], tb, btb);
      acc += ta + tb;
      if constexpr (kBound) bacc += bta + btb;
    }
    terms(bx[nb - 2], by[nb - 2], ta, bta);
    terms(bx[nb - 1], by[nb - 1], tb, btb);
    acc += ta * mask_a + tb * mask_b;
    score = lane_sum(acc);
    if constexpr (kBound) bacc += bta * mask_a + btb * mask_b;
    bound = kBound ? lane_sum(bacc) : score;
  }

  double variance(int k, bool all_points) const {
    const float c = cos_f[k], s = sin_f[k];
    const Extremes e = extremes(k, all_points);
    Block n1{}, s1{}, ss1{}, n2{}, s2{}, ss2{};
    const Block one = splat(1.f), zero{};
    const std::size_t nb = bx.size();
    for (std::size_t b = 0; b < nb; ++b) {
      const Block p = bx[b] * c + by[b] * s;
      const Block q = by[b] * c - bx[b] * s;
      const Block dp = vmin(p - e.pmin, e.pmax - p);
      const Block dq = vmin(q - e.qmin, e.qmax - q);
      const Block mask = b + 2 == nb ? mask_a : (b + 1 == nb ? mask_b : one);
      // Points equally near both edges belong to neither set (the reference's strict comparisons).
      const Block m1 = (dp < dq ? one : zero) * mask, m2 = (dq < dp ? one : zero) * mask;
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
        closeness<false>(k, 0.0, all_points, s, b);
        return s;
      }
    }
    return 0;
  }

  // The best score so far and every grid index that reached it.
  struct Best {
    double score = -std::numeric_limits<double>::infinity();
    std::vector<int> ties;
    void offer(double s, int k) {
      if (s > score) {
        score = s;
        ties.assign(1, k);
      } else if (s == score) {
        ties.push_back(k);
      }
    }
  };

  // Among equal best scores: the lowest index (the reference), or the smallest rectangle and then the
  // lowest index. Areas within a relative 1e-9 count as equal, so float rounding of the edges cannot decide.
  int resolve_ties(std::vector<int> ties, bool all_points) const {
    if (ties.empty()) return 0;  // unreachable with finite input: every score beats -inf
    std::sort(ties.begin(), ties.end());
    if (params.tie_break == LShapeTieBreak::first || ties.size() == 1) return ties.front();
    int best_k = ties.front();
    double best_area = -area(best_k, all_points);
    for (std::size_t i = 1; i < ties.size(); ++i) {
      const double a = -area(ties[i], all_points);
      if (a < best_area * (1 - 1e-9)) best_area = a, best_k = ties[i];
    }
    return best_k;
  }

  void search_all(bool all_points, Best& best) {
    for (int k = 0; k < grid(); ++k) best.offer(score(k, all_points), k);
  }

  // Prunes only blocks whose bound is strictly below the best score, so every angle that ties with the
  // best is scored too and the tie rule sees the same candidates as the exhaustive search.
  void search_branch_and_bound(Best& best) {
    struct Node {
      double bound;       // no angle in [lo, hi] scores higher
      int lo, hi, centre;  // grid indices; the centre is already scored
    };
    auto lower_priority = [](const Node& a, const Node& b) {
      return a.bound < b.bound || (a.bound == b.bound && a.lo > b.lo);
    };
    std::priority_queue<Node, std::vector<Node>, decltype(lower_priority)> open(lower_priority);
    auto visit = [&](int lo, int hi) {
      const int c = lo + (hi - lo) / 2;
      double s = 0, b = 0;
      ++evaluations;
      if (lo == hi) {
        closeness<false>(c, 0.0, false, s, b);
      } else {
        closeness<true>(c, std::max(c - lo, hi - c) * step_rad, false, s, b);
        open.push({b, lo, hi, c});
      }
      best.offer(s, c);
    };
    for (int lo = 0; lo < grid(); lo += kTopBlock) visit(lo, std::min(lo + kTopBlock, grid()) - 1);
    while (!open.empty()) {
      const Node node = open.top();
      open.pop();
      // Strictly below the best: nothing in the block can win or tie (and nothing left in the queue can).
      if (node.bound < best.score) break;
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
void check_sizes(std::span<const float> x, std::span<const float> y) {
  if (x.size() != y.size())
    throw Error("L-shape fit: x has " + std::to_string(x.size()) + " entries, y has " + std::to_string(y.size()));
  if (x.empty()) throw Error("L-shape fit: no points");
}

[[noreturn]] void throw_nonfinite(std::span<const float> x, std::span<const float> y) {
  std::size_t i = 0;
  while (i < x.size() && std::isfinite(x[i]) && std::isfinite(y[i])) ++i;
  throw Error("L-shape fit: point " + std::to_string(i) + " has a non-finite coordinate");
}
}  // namespace

LShapeResult LShapeFitter::fit(std::span<const float> x, std::span<const float> y) {
  check_sizes(x, y);
  Impl& m = *impl_;
  if (!m.load(x, y)) throw_nonfinite(x, y);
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
  Impl::Best best;
  if (m.params.exhaustive) {
    m.search_all(true, best);
  } else if (m.params.criterion == LShapeCriterion::closeness) {
    m.search_branch_and_bound(best);
  } else {
    m.search_all(false, best);
  }
  const int best_k = m.resolve_ties(best.ties, m.params.exhaustive);
  out.angle_index = best_k;
  out.score = best.score;
  out.ties = static_cast<int>(best.ties.size());
  out.evaluations = m.evaluations;
  out.rect = enclosing_rectangle(x, y, best_k * m.step_rad);
  return out;
}

double LShapeFitter::score_at(std::span<const float> x, std::span<const float> y, int index) {
  check_sizes(x, y);
  if (index < 0 || index >= grid_size())
    throw Error("L-shape score_at: index " + std::to_string(index) + " outside the grid of " +
                std::to_string(grid_size()) + " angles");
  if (!impl_->load(x, y)) throw_nonfinite(x, y);
  return impl_->score(index, true);
}

LShapeResult fit_lshape(std::span<const float> x, std::span<const float> y, const LShapeParams& params) {
  LShapeFitter fitter(params);
  return fitter.fit(x, y);
}

}  // namespace psa::preprocess
