#pragma once
// The machinery behind KdTree3's searches, shared by kdtree.cpp and the HDBSCAN MST (hdbscan_mst.cpp) and by
// nothing else: box distances in double and in branch-free float, the allocation-free walk stacks and the
// leaf-to-root walk. Private to psa_preprocess; the public API is psa/preprocess/cluster/kdtree.hpp.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "psa/preprocess/cluster/kdtree.hpp"

namespace psa::preprocess {

// Distance from a point inside a node's box to the box's boundary: every point outside the box is at
// least this far away, which lets a search that starts at the query's leaf stop climbing early.
inline double inner_dist(const KdTree3::Node& nd, double px, double py, double pz) {
  double d = std::min(px - nd.lo[0], nd.hi[0] - px);
  d = std::min(d, std::min(py - nd.lo[1], nd.hi[1] - py));
  d = std::min(d, std::min(pz - nd.lo[2], nd.hi[2] - pz));
  return std::max(d, 0.0);
}

// Squared distance between two nodes' boxes (0 if they overlap).
inline double box_box_dist2(const KdTree3::Node& a, const KdTree3::Node& b) {
  double d = 0;
  for (int k = 0; k < 3; ++k) {
    const double t = a.lo[k] > b.hi[k] ? double(a.lo[k]) - b.hi[k] : (b.lo[k] > a.hi[k] ? double(b.lo[k]) - a.hi[k] : 0.0);
    d += t * t;
  }
  return d;
}

// A query box for box_dist2_float: x y z and a fourth lane, which is ignored.
struct FloatBox {
  alignas(16) float lo[4] = {0, 0, 0, 0};
  alignas(16) float hi[4] = {0, 0, 0, 0};
};
inline FloatBox float_box(const KdTree3::Node& nd) { return {{nd.lo[0], nd.lo[1], nd.lo[2], 0}, {nd.hi[0], nd.hi[1], nd.hi[2], 0}}; }
inline FloatBox float_box(float x, float y, float z) { return {{x, y, z, 0}, {x, y, z, 0}}; }

// Squared distance between a node's box and a query box (a point: lo = hi), in float and without branches.
// It is within a relative 3e-7 of the exact value (five roundings of 2^-24), so a search that prunes with it
// must widen its bound by kFloatPruneMargin.
inline float box_dist2_float(const KdTree3::Node& nd, const FloatBox& q) {
#if defined(__SSE2__)
  static_assert(offsetof(KdTree3::Node, hi) == offsetof(KdTree3::Node, lo) + 3 * sizeof(float), "Node keeps lo and hi adjacent");
  // Unaligned 4-float loads of lo and hi; their fourth lanes (hi[0], begin) are zeroed by the mask.
  const __m128 lo = _mm_loadu_ps(nd.lo), hi = _mm_loadu_ps(nd.hi);
  const __m128 t = _mm_max_ps(_mm_max_ps(_mm_sub_ps(lo, _mm_load_ps(q.hi)), _mm_sub_ps(_mm_load_ps(q.lo), hi)),
                              _mm_setzero_ps());
  const __m128 xyz = _mm_and_ps(t, _mm_castsi128_ps(_mm_set_epi32(0, -1, -1, -1)));
  const __m128 sq = _mm_mul_ps(xyz, xyz);
  alignas(16) float v[4];
  _mm_store_ps(v, sq);
  return (v[0] + v[1]) + v[2];
#else
  float d = 0;
  for (int k = 0; k < 3; ++k) {
    const float t = std::max(std::max(nd.lo[k] - q.hi[k], q.lo[k] - nd.hi[k]), 0.0f);
    d += t * t;
  }
  return d;
#endif
}
inline constexpr double kFloatPruneMargin = 1 + 4e-6;
// The float bound for such tests: a float value (box distance, or a weight from float distances) above it is
// certainly above the exact bound b. +inf below 1e-30 and above 1e38, where float underflow or overflow could
// exceed the margin: there the float test never prunes.
inline float float_bound(double b) {
  return (b < 1e-30 || !(b < 1e38)) ? std::numeric_limits<float>::infinity()
                                    : static_cast<float>(b * kFloatPruneMargin);
}

// Squared distance from a point to a node's box.
inline double box_dist2(const KdTree3::Node& nd, double px, double py, double pz) {
  double d = 0, t;
  t = px < nd.lo[0] ? nd.lo[0] - px : (px > nd.hi[0] ? px - nd.hi[0] : 0.0);
  d += t * t;
  t = py < nd.lo[1] ? nd.lo[1] - py : (py > nd.hi[1] ? py - nd.hi[1] : 0.0);
  d += t * t;
  t = pz < nd.lo[2] ? nd.lo[2] - pz : (pz > nd.hi[2] ? pz - nd.hi[2] : 0.0);
  d += t * t;
  return d;
}

// No distance: the entries of a plain depth-first walk.
struct NoDistance {};

// The stack of a depth-first walk over KdTree3 nodes, without heap allocation: a walk that pops one node and
// pushes its two children holds at most depth + 1 entries, and median splits keep the depth <= 33 for any
// 32-bit point count. With Distance = float each entry also carries its node's box distance, computed once at the
// push and tested again at the pop, when the search bound may have shrunk. Nodes and distances sit in separate
// arrays: the walk reads the node ids far more often than the distances.
template <class Distance>
class WalkStack {
  static constexpr bool kCarriesDistance = !std::is_same_v<Distance, NoDistance>;

 public:
  void clear() { size_ = 0; }
  bool empty() const { return size_ == 0; }
  std::int32_t top_node() const { return nodes_[size_ - 1]; }
  Distance top_distance() const
    requires kCarriesDistance
  {
    return dist_[size_ - 1];
  }
  void pop_back() { --size_; }
  void push_back(std::int32_t node, Distance distance = Distance{}) {
    if (size_ == kCapacity) throw std::length_error("KD-tree walk deeper than " + std::to_string(kCapacity));
    nodes_[size_] = node;
    if constexpr (kCarriesDistance) dist_[size_] = distance;
    ++size_;
  }

 private:
  static constexpr std::size_t kCapacity = 128;
  std::int32_t nodes_[kCapacity];
  Distance dist_[kCarriesDistance ? kCapacity : 1];
  std::size_t size_ = 0;
};

using NodeStack = WalkStack<NoDistance>;
using DistanceNodeStack = WalkStack<float>;

// Pushes a node's children so that the nearer one (smaller bound) pops first; a stack that carries distances
// keeps them with the nodes.
template <class Distance, class Bound>
void push_children_nearer_first(WalkStack<Distance>& stack, const KdTree3::Node& nd, Bound d_left, Bound d_right) {
  const auto entry = [](Bound d) {
    if constexpr (std::is_same_v<Distance, NoDistance>)
      return NoDistance{};
    else
      return static_cast<Distance>(d);
  };
  if (d_left <= d_right) {
    stack.push_back(nd.right, entry(d_right)), stack.push_back(nd.left, entry(d_left));
  } else {
    stack.push_back(nd.left, entry(d_left)), stack.push_back(nd.right, entry(d_right));
  }
}

// The search walk shared by the kNN and the MST: from leaf `leaf` up through its ancestors; at each, stop if
// enclosed(ancestor) (the query's bound lies inside its box, so nothing outside can matter), else walk the
// sibling subtree depth-first, nearer child first, by float box distance to `qbox`. skip(node, box distance)
// prunes a node; visit(leaf) scans one and returns true to end the whole walk.
template <class Enclosed, class Skip, class Visit>
void climb_from_leaf(const std::vector<KdTree3::Node>& nodes, std::int32_t leaf, const FloatBox& qbox,
                     DistanceNodeStack& stack, Enclosed&& enclosed, Skip&& skip, Visit&& visit) {
  for (std::int32_t from = leaf, up = nodes[leaf].parent; up >= 0; from = up, up = nodes[up].parent) {
    if (enclosed(nodes[from])) return;
    const std::int32_t sibling = nodes[up].left == from ? nodes[up].right : nodes[up].left;
    stack.clear();
    stack.push_back(sibling, box_dist2_float(nodes[sibling], qbox));
    while (!stack.empty()) {
      const std::int32_t id = stack.top_node();
      const float box = stack.top_distance();
      stack.pop_back();
      if (skip(id, box)) continue;
      const KdTree3::Node& nd = nodes[id];
      if (nd.leaf()) {
        if (visit(id)) return;
        continue;
      }
      push_children_nearer_first(stack, nd, box_dist2_float(nodes[nd.left], qbox),
                                 box_dist2_float(nodes[nd.right], qbox));
    }
  }
}

}  // namespace psa::preprocess
