#pragma once
// A static 3-D KD-tree over a point subset, built for the all-points queries HDBSCAN makes (k nearest
// neighbours of every point, nearest point of another component). Points are copied once into tree order
// (structure of arrays) so that leaves are contiguous in memory.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace psa::preprocess {

class KdTree3 {
 public:
  struct Node {
    float lo[3], hi[3];      // bounding box of the node's points
    std::uint32_t begin, end;  // range in tree order
    std::int32_t left = -1, right = -1;  // children; -1 for a leaf
    std::int32_t parent = -1;            // -1 for the root
    bool leaf() const { return left < 0; }
  };

  // xyz: n points as x0 y0 z0 x1 y1 z1 ...; must be finite (checked by the caller).
  KdTree3(const float* xyz, std::uint32_t n, std::uint32_t leaf_size = 16);

  std::uint32_t size() const { return static_cast<std::uint32_t>(x_.size()); }
  const std::vector<Node>& nodes() const { return nodes_; }
  // Tree-order coordinates and the input index of each tree-order slot.
  const std::vector<float>& x() const { return x_; }
  const std::vector<float>& y() const { return y_; }
  const std::vector<float>& z() const { return z_; }
  const std::vector<std::uint32_t>& index() const { return index_; }

  // Which implementation all_knn uses. All give the same distances bit for bit (the SIMD ones filter in float
  // with a proven margin and finish in double); only the speed differs.
  enum class KnnKernel {
    automatic,  // AVX-512 when the CPU has it, else AVX2, else portable
    portable,   // scalar code, any CPU
    avx512,     // one SIMD lane per query (16 queries at once); psa::Error if the CPU lacks AVX-512F
    avx2,       // the same with 8 lanes; psa::Error if the CPU lacks AVX2
  };
  static bool avx512_available();
  static bool avx2_available();

  // For every point (tree order), the squared distances and tree-order ids of its k nearest points including
  // itself, as a max-heap: slot 0 holds the k-th (largest) distance, the others are in no particular order.
  // Output arrays have size() * k entries (when there are fewer than k points, the rest are inf / UINT32_MAX).
  void all_knn(int k, std::vector<double>& dist2, std::vector<std::uint32_t>& ids,
               KnnKernel kernel = KnnKernel::automatic) const;
  // The same search with only the k-th squared distance per point (kth_dist2: size() entries) besides the ids
  // (same layout and order as all_knn's): what HDBSCAN needs, at a third of the output.
  void all_knn_ids(int k, std::vector<double>& kth_dist2, std::vector<std::uint32_t>& ids,
                   KnnKernel kernel = KnnKernel::automatic) const;

  // Distance from a point inside a node's box to the box's boundary: every point outside the box is at
  // least this far away, which lets a search that starts at the query's leaf stop climbing early.
  static double inner_dist(const Node& nd, double px, double py, double pz) {
    double d = std::min(px - nd.lo[0], nd.hi[0] - px);
    d = std::min(d, std::min(py - nd.lo[1], nd.hi[1] - py));
    d = std::min(d, std::min(pz - nd.lo[2], nd.hi[2] - pz));
    return std::max(d, 0.0);
  }

  // Squared distance between two nodes' boxes (0 if they overlap).
  static double box_box_dist2(const Node& a, const Node& b) {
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
  static FloatBox float_box(const Node& nd) { return {{nd.lo[0], nd.lo[1], nd.lo[2], 0}, {nd.hi[0], nd.hi[1], nd.hi[2], 0}}; }
  static FloatBox float_box(float x, float y, float z) { return {{x, y, z, 0}, {x, y, z, 0}}; }

  // Squared distance between a node's box and a query box (a point: lo = hi), in float and without branches.
  // It is within a relative 3e-7 of the exact value (five roundings of 2^-24), so a search that prunes with it
  // must widen its bound by kFloatPruneMargin.
  static float box_dist2_float(const Node& nd, const FloatBox& q) {
#if defined(__SSE2__)
    static_assert(offsetof(Node, hi) == offsetof(Node, lo) + 3 * sizeof(float), "Node keeps lo and hi adjacent");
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
  static constexpr double kFloatPruneMargin = 1 + 4e-6;
  // The float bound for such tests: a float value (box distance, or a weight from float distances) above it is
  // certainly above the exact bound b. +inf below 1e-30 and above 1e38, where float underflow or overflow could
  // exceed the margin: there the float test never prunes.
  static float float_bound(double b) {
    return (b < 1e-30 || !(b < 1e38)) ? std::numeric_limits<float>::infinity()
                                      : static_cast<float>(b * kFloatPruneMargin);
  }

  // Squared distance from a point to a node's box.
  static double box_dist2(const Node& nd, double px, double py, double pz) {
    double d = 0, t;
    t = px < nd.lo[0] ? nd.lo[0] - px : (px > nd.hi[0] ? px - nd.hi[0] : 0.0);
    d += t * t;
    t = py < nd.lo[1] ? nd.lo[1] - py : (py > nd.hi[1] ? py - nd.hi[1] : 0.0);
    d += t * t;
    t = pz < nd.lo[2] ? nd.lo[2] - pz : (pz > nd.hi[2] ? pz - nd.hi[2] : 0.0);
    d += t * t;
    return d;
  }

 private:
  struct BuildPoint;  // a point during the build (kdtree.cpp)
  struct Box;         // a bounding box during the build
  std::int32_t build(BuildPoint* pts, std::uint64_t* keys, std::uint64_t* tmp, const float* xyz, std::uint32_t begin,
                     std::uint32_t end, std::uint32_t leaf_size, const Box& box);
  std::vector<float> x_, y_, z_;
  std::vector<std::uint32_t> index_;
  std::vector<Node> nodes_;
};

// The stack of a depth-first walk over KdTree3 nodes, without heap allocation: a walk that pops one node and
// pushes its two children holds at most depth + 1 nodes, and median splits keep the depth <= 33 for any
// 32-bit point count.
class NodeStack {
 public:
  void clear() { size_ = 0; }
  bool empty() const { return size_ == 0; }
  std::int32_t back() const { return nodes_[size_ - 1]; }
  void pop_back() { --size_; }
  void push_back(std::int32_t node) {
    if (size_ == kCapacity) throw std::length_error("KD-tree walk deeper than " + std::to_string(kCapacity));
    nodes_[size_++] = node;
  }

 private:
  static constexpr std::size_t kCapacity = 128;
  std::int32_t nodes_[kCapacity];
  std::size_t size_ = 0;
};

// The same walk where each entry carries its node's (float) box distance, computed once at the push and tested
// again at the pop, when the search bound may have shrunk.
class DistanceNodeStack {
 public:
  void clear() { size_ = 0; }
  bool empty() const { return size_ == 0; }
  std::int32_t top_node() const { return nodes_[size_ - 1]; }
  float top_distance() const { return dist_[size_ - 1]; }
  void pop_back() { --size_; }
  void push_back(std::int32_t node, float dist) {
    if (size_ == kCapacity) throw std::length_error("KD-tree walk deeper than " + std::to_string(kCapacity));
    nodes_[size_] = node, dist_[size_] = dist, ++size_;
  }
  // Pushes a node's children so that the nearer one pops first.
  void push_children_nearer_first(const KdTree3::Node& nd, float d_left, float d_right) {
    if (d_left <= d_right) {
      push_back(nd.right, d_right), push_back(nd.left, d_left);
    } else {
      push_back(nd.left, d_left), push_back(nd.right, d_right);
    }
  }

 private:
  static constexpr std::size_t kCapacity = 128;
  std::int32_t nodes_[kCapacity];
  float dist_[kCapacity];
  std::size_t size_ = 0;
};

// The search walk shared by the kNN and the MST: from leaf `leaf` up through its ancestors; at each, stop if
// enclosed(ancestor) (the query's bound lies inside its box, so nothing outside can matter), else walk the
// sibling subtree depth-first, nearer child first, by float box distance to `qbox`. skip(node, box distance)
// prunes a node; visit(leaf) scans one and returns true to end the whole walk.
template <class Enclosed, class Skip, class Visit>
void climb_from_leaf(const std::vector<KdTree3::Node>& nodes, std::int32_t leaf, const KdTree3::FloatBox& qbox,
                     DistanceNodeStack& stack, Enclosed&& enclosed, Skip&& skip, Visit&& visit) {
  for (std::int32_t from = leaf, up = nodes[leaf].parent; up >= 0; from = up, up = nodes[up].parent) {
    if (enclosed(nodes[from])) return;
    const std::int32_t sibling = nodes[up].left == from ? nodes[up].right : nodes[up].left;
    stack.clear();
    stack.push_back(sibling, KdTree3::box_dist2_float(nodes[sibling], qbox));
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
      stack.push_children_nearer_first(nd, KdTree3::box_dist2_float(nodes[nd.left], qbox),
                                       KdTree3::box_dist2_float(nodes[nd.right], qbox));
    }
  }
}

// Depth-first traversal helper: pushes a node's children so that the nearer one (smaller bound) pops first.
template <class Stack>
void push_children_nearer_first(Stack& stack, const KdTree3::Node& nd, double d_left, double d_right) {
  if (d_left <= d_right) {
    stack.push_back(nd.right);
    stack.push_back(nd.left);
  } else {
    stack.push_back(nd.left);
    stack.push_back(nd.right);
  }
}

// The one distance formula every HDBSCAN stage (and its brute-force test) uses, so results agree bit for bit.
// The sources that use it are compiled with -ffp-contract=off: a fused multiply-add (which GCC would emit inside
// the AVX-512 kernel) rounds differently.
inline double squared_distance(double ax, double ay, double az, double bx, double by, double bz) {
  const double dx = ax - bx, dy = ay - by, dz = az - bz;
  return dx * dx + dy * dy + dz * dz;
}

}  // namespace psa::preprocess
