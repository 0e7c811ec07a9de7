// Core distances and the exact mutual-reachability minimum spanning tree (Boruvka over a KD-tree).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>

#include "psa/common/error.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/kdtree.hpp"
#include "psa/preprocess/cluster/union_find.hpp"

#include "kdtree_walk.hpp"
#include "simd_platform.hpp"

namespace psa::preprocess {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kInf = std::numeric_limits<double>::infinity();


struct Candidate {
  double w = kInf;  // squared mutual-reachability distance
  std::uint32_t a = 0, b = 0;
};

// Sorts spanning-tree edges by (weight, a, b). A least-significant-digit radix sort on the weight's bits (weights
// are >= 0, so their bits order like their values; 11-bit digits, passes where every edge has the same digit
// skipped), then runs of equal weight ordered by (a, b): 3x faster than std::sort's comparisons here.
void sort_edges(std::vector<MstEdge>& edges) {
  const std::size_t n = edges.size();
  std::vector<std::uint64_t> key(n), key_tmp(n);
  std::vector<MstEdge> tmp(n);
  for (std::size_t i = 0; i < n; ++i) std::memcpy(&key[i], &edges[i].weight, sizeof(double));
  constexpr int kBits = 11, kPasses = (64 + kBits - 1) / kBits;
  constexpr std::size_t kBuckets = std::size_t{1} << kBits;
  std::vector<std::uint32_t> count(kPasses * kBuckets, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (int p = 0; p < kPasses; ++p) ++count[p * kBuckets + ((key[i] >> (p * kBits)) & (kBuckets - 1))];
  for (int p = 0; p < kPasses; ++p) {
    std::uint32_t* c = &count[p * kBuckets];
    if (std::find(c, c + kBuckets, static_cast<std::uint32_t>(n)) != c + kBuckets) continue;  // one digit for all
    std::uint32_t sum = 0;
    for (std::size_t b = 0; b < kBuckets; ++b) {
      const std::uint32_t k = c[b];
      c[b] = sum, sum += k;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t dst = c[(key[i] >> (p * kBits)) & (kBuckets - 1)]++;
      tmp[dst] = edges[i], key_tmp[dst] = key[i];
    }
    edges.swap(tmp), key.swap(key_tmp);
  }
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i + 1;
    while (j < n && edges[j].weight == edges[i].weight) ++j;
    if (j - i > 1)
      std::sort(edges.begin() + i, edges.begin() + j,
                [](const MstEdge& l, const MstEdge& r) { return l.a < r.a || (l.a == r.a && l.b < r.b); });
    i = j;
  }
}

#ifdef PSA_HAVE_X86_SIMD
// The queries of one leaf-block search, one per SIMD lane.
struct MstLanes {
  alignas(64) float x[16], y[16], z[16], core[16];  // float coordinates and squared core distances
  std::uint32_t slot[16];                           // tree slots
  std::uint32_t count = 0;
  std::uint32_t component = 0;
};

// GCC 12's intrinsics start from _mm512_undefined_ps(), which -Wmaybe-uninitialized reports (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// For every point i of [begin, end) outside the lanes' component: the mutual-reachability weights to all lanes
// at once in float, and the exact double weight only for lanes that could beat the component's best edge.
__attribute__((target("avx512f"))) void mst_scan_leaf_avx512(const MstLanes& q, const float* X, const float* Y,
                                                             const float* Z, const float* core2f,
                                                             const double* core2, const std::uint32_t* comp,
                                                             std::uint32_t begin, std::uint32_t end,
                                                             Candidate& bc) {
  const __m512 qx = _mm512_load_ps(q.x), qy = _mm512_load_ps(q.y), qz = _mm512_load_ps(q.z);
  const __m512 qc = _mm512_load_ps(q.core);
  const auto valid = static_cast<__mmask16>((1u << q.count) - 1u);
  __m512 filter = _mm512_set1_ps(float_bound(bc.w));
  for (std::uint32_t i = begin; i < end; ++i) {
    if (comp[i] == q.component) continue;
    const __m512 dx = _mm512_sub_ps(qx, _mm512_set1_ps(X[i]));
    const __m512 dy = _mm512_sub_ps(qy, _mm512_set1_ps(Y[i]));
    const __m512 dz = _mm512_sub_ps(qz, _mm512_set1_ps(Z[i]));
    const __m512 d = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)), _mm512_mul_ps(dz, dz));
    const __m512 w = _mm512_max_ps(_mm512_max_ps(d, qc), _mm512_set1_ps(core2f[i]));
    auto m = static_cast<unsigned>(_mm512_cmp_ps_mask(w, filter, _CMP_LE_OQ) & valid);
    while (m) {
      const std::uint32_t s = q.slot[__builtin_ctz(m)];
      m &= m - 1;
      const double wd = std::max({core2[s], core2[i], squared_distance(X[s], Y[s], Z[s], X[i], Y[i], Z[i])});
      if (wd < bc.w) {
        bc = {wd, s, i};
        filter = _mm512_set1_ps(float_bound(bc.w));
      }
    }
  }
}
#pragma GCC diagnostic pop
#endif

// Boruvka's algorithm on the complete mutual-reachability graph of the tree's points, in tree slots and squared
// weights: every round finds each component's lightest edge to another component and joins along them.
class BoruvkaMst {
 public:
  BoruvkaMst(const KdTree3& tree, const std::vector<double>& core2, std::vector<std::uint32_t>& knn_id, int k,
             const HdbscanParams& params, HdbscanResult& stats)
      : nodes_(tree.nodes()), X_(tree.x()), Y_(tree.y()), Z_(tree.z()), core2_(core2),
        core2f_(core2.begin(), core2.end()), knn_id_(knn_id), k_(static_cast<std::uint32_t>(k)),
        points_(static_cast<std::uint32_t>(core2.size())), approximate_(params.approximate_mst), stats_(stats),
        uf_(points_), component_(points_), node_component_(nodes_.size()), best_(points_), lower_(core2),
        open_neighbours_(points_, k_), node_min_lower_(nodes_.size()), stale_bound_(nodes_.size(), kInf) {
#ifdef PSA_HAVE_X86_SIMD
    simd_ = params.simd && KdTree3::avx512_available();
#endif
    compute_node_min_core();
    leaf_of_.resize(points_);
    for (std::size_t node = 0; node < nodes_.size(); ++node)
      if (nodes_[node].leaf())
        for (std::uint32_t i = nodes_[node].begin; i < nodes_[node].end; ++i) leaf_of_[i] = static_cast<std::int32_t>(node);
  }

  std::vector<MstEdge> run() {
    std::vector<MstEdge> edges;
    edges.reserve(points_ - 1);
    std::uint32_t components = points_;
    bool bounds_reset = false;
    while (components > 1) {
      ++stats_.boruvka_rounds;
      label_components();
      bound_from_neighbour_lists();
      compute_node_min_lower();
      search_query_tree();
      if (approximate_) keep_stale_bounds();
      const std::uint32_t added = join_components(edges);
      components -= added;
      if (added == 0 && approximate_ && !bounds_reset) {
        std::fill(stale_bound_.begin(), stale_bound_.end(), kInf);
        bounds_reset = true;
        continue;
      }
      if (added == 0) throw Error("internal error: Boruvka made no progress");
      bounds_reset = false;
    }
    return edges;
  }

 private:
  // Per node, the smallest squared core distance below it (children have larger ids than parents).
  void compute_node_min_core() {
    node_min_core_.assign(nodes_.size(), kInf);
    for (std::size_t node = nodes_.size(); node-- > 0;) {
      const auto& nd = nodes_[node];
      if (nd.leaf()) {
        for (std::uint32_t i = nd.begin; i < nd.end; ++i) node_min_core_[node] = std::min(node_min_core_[node], core2_[i]);
      } else {
        node_min_core_[node] = std::min(node_min_core_[nd.left], node_min_core_[nd.right]);
      }
    }
  }

  // Each point's component, each node's component when all its points share one (else -1, so that queries from
  // that component can skip the node), and no candidate edge yet.
  void label_components() {
    for (std::uint32_t q = 0; q < points_; ++q) component_[q] = uf_.find(q);
    for (std::size_t node = nodes_.size(); node-- > 0;) {
      const auto& nd = nodes_[node];
      if (nd.leaf()) {
        std::int64_t shared = component_[nd.begin];
        for (std::uint32_t i = nd.begin + 1; i < nd.end && shared >= 0; ++i)
          if (component_[i] != shared) shared = -1;
        node_component_[node] = shared;
      } else {
        node_component_[node] = node_component_[nd.left] == node_component_[nd.right] ? node_component_[nd.left] : -1;
      }
    }
    for (std::uint32_t q = 0; q < points_; ++q) best_[q] = Candidate{};
  }

  // Cheap first bounds from the k-nearest-neighbour lists. A kNN edge (q, r) weighs max(core q, core r): its
  // length is at most core q, the k-th distance. So q's best one is its open neighbour of smallest core
  // distance. Neighbours found in q's own component stay there for good, so they are dropped from q's list
  // (a branch-free compaction: which ones go is unpredictable) and later rounds only look at the few left.
  // Every edge at q weighs at least core(q): once the component's bound is there, q has nothing to offer
  // (its list is then cleaned in a later round).
  void bound_from_neighbour_lists() {
    for (std::uint32_t q = 0; q < points_; ++q) {
      Candidate& best = best_[component_[q]];
      const double core_q = core2_[q];
      if (!(best.w > core_q)) continue;
      const std::uint32_t own = component_[q];
      std::uint32_t* neighbours = &knn_id_[std::size_t{q} * k_];
      const std::uint32_t open = open_neighbours_[q];
      std::uint32_t kept = 0, best_neighbour = 0;
      double best_core = kInf;
      for (std::uint32_t j = 0; j < open; ++j) {
        const std::uint32_t r = neighbours[j];
        const bool outside = component_[r] != own;
        neighbours[kept] = r;
        kept += outside;
        const double core_r = outside ? core2_[r] : kInf;
        const bool better = core_r < best_core;
        best_core = better ? core_r : best_core;
        best_neighbour = better ? r : best_neighbour;
      }
      open_neighbours_[q] = kept;
      const double w = std::max(core_q, best_core);
      if (w < best.w) best = {w, q, best_neighbour};
    }
  }

  // Per node, the smallest lower bound of its points.
  void compute_node_min_lower() {
    for (std::size_t node = nodes_.size(); node-- > 0;) {
      const auto& nd = nodes_[node];
      if (nd.leaf()) {
        double smallest = kInf;
        for (std::uint32_t i = nd.begin; i < nd.end; ++i) smallest = std::min(smallest, lower_[i]);
        node_min_lower_[node] = smallest;
      } else {
        node_min_lower_[node] = std::min(node_min_lower_[nd.left], node_min_lower_[nd.right]);
      }
    }
  }

  // Edges from query point q to the points of `nd` outside q's component `c`, into `best`.
  void scan_points(std::uint32_t q, const KdTree3::Node& nd, std::uint32_t c, Candidate& best) const {
    const double qx = X_[q], qy = Y_[q], qz = Z_[q];
    for (std::uint32_t i = nd.begin; i < nd.end; ++i) {
      if (component_[i] == c) continue;
      const double w = std::max({core2_[q], core2_[i], squared_distance(qx, qy, qz, X_[i], Y_[i], Z_[i])});
      if (w < best.w) best = {w, q, i};
    }
  }

  // Walks the tree as a query tree. A subtree of one component c is dropped when the smallest lower bound of its
  // points, or the absence of any other-component node within best[c] of its box, proves that none of its points
  // has an edge lighter than best[c]: interior parts of large components go at once. Leaves in tree order (left
  // first), as the bounds tighten along it.
  void search_query_tree() {
    query_stack_.clear();
    query_stack_.push_back(0);
    while (!query_stack_.empty()) {
      const std::int32_t id = query_stack_.top_node();
      query_stack_.pop_back();
      const auto& nd = nodes_[id];
      if (!nd.leaf()) {
        if (node_component_[id] >= 0 && !subtree_may_improve(id, static_cast<std::uint32_t>(node_component_[id]))) continue;
        query_stack_.push_back(nd.right);
        query_stack_.push_back(nd.left);
        continue;
      }
      // `cap` is +inf except in the approximate mode, where it is the leaf's stale bound from earlier rounds.
      const double cap = approximate_ ? stale_bound_[id] : kInf;
      if (node_component_[id] < 0) {
        for (std::uint32_t q = nd.begin; q < nd.end; ++q) search_from_point(q, cap);
      } else {
        search_from_leaf(id, cap);
      }
    }
  }

  // Whether any point of subtree `query_node` (all of component c) could have an edge lighter than best[c].
  bool subtree_may_improve(std::int32_t query_node, std::uint32_t c) {
    const auto& query = nodes_[query_node];
    const double bound = best_[c].w, query_lower = node_min_lower_[query_node];
    if (query_lower >= bound) return false;
    probe_.clear();
    probe_.push_back(0);
    while (!probe_.empty()) {
      const std::int32_t id = probe_.top_node();
      probe_.pop_back();
      if (node_component_[id] == c) continue;
      const auto& nd = nodes_[id];
      if (std::max({query_lower, node_min_core_[id], box_box_dist2(nd, query)}) >= bound) continue;
      if (nd.leaf()) return true;
      probe_.push_back(nd.right);
      probe_.push_back(nd.left);
    }
    return false;
  }

  // One point's search, for leaves whose points belong to several components. Starts at q's own leaf and
  // climbs, searching each sibling subtree; stops once the ball of the current bound around q lies inside the
  // ancestor's box (nothing outside it can be lighter). Nearby edges are found first, so the bound shrinks
  // before the far parts of the tree are looked at.
  void search_from_point(std::uint32_t q, double cap) {
    const std::uint32_t c = component_[q];
    Candidate& best = best_[c];
    if (lower_[q] >= std::min(best.w, cap)) return;  // every edge at q weighs at least core(q) and lower[q]
    ++stats_.boruvka_searches;
    const double qx = X_[q], qy = Y_[q], qz = Z_[q];
    const std::int32_t leaf = leaf_of_[q];
    if (node_component_[leaf] != c) scan_points(q, nodes_[leaf], c, best);
    climb_from_leaf(
        nodes_, leaf, float_box(qx, qy, qz), climb_stack_,
        [&](const KdTree3::Node& ancestor) {
          const double inner = inner_dist(ancestor, qx, qy, qz);
          return inner * inner >= std::min(best.w, cap);
        },
        [&](std::int32_t id, float box) {
          if (node_component_[id] == c) return true;
          // Float box distances are pruned against the bound widened by their error margin.
          const double bound = std::min(best.w, cap);
          return std::max(lower_[q], node_min_core_[id]) >= bound || box > float_bound(bound);
        },
        [&](std::int32_t id) {
          scan_points(q, nodes_[id], c, best);
          return false;
        });
    lower_[q] = std::max(lower_[q], std::min(best.w, cap));
  }

  // A leaf whose points all belong to one component searches for all of them at once: one climb with the leaf's
  // box and the smallest lower bound of its active points prunes whole subtrees for every one of them. (The
  // leaf itself is all component c.)
  void search_from_leaf(std::int32_t leaf_id, double cap) {
    const auto& leaf = nodes_[leaf_id];
    const auto c = static_cast<std::uint32_t>(node_component_[leaf_id]);
    Candidate& best = best_[c];
    active_.clear();
    double leaf_lower = kInf;
    for (std::uint32_t q = leaf.begin; q < leaf.end; ++q)
      if (lower_[q] < std::min(best.w, cap)) active_.push_back(q), leaf_lower = std::min(leaf_lower, lower_[q]);
    if (active_.empty()) return;
    stats_.boruvka_searches += active_.size();
    const bool lanes = load_lanes(c);
    climb_from_leaf(
        nodes_, leaf_id, float_box(leaf), climb_stack_,
        [&](const KdTree3::Node& ancestor) {
          const double bound = std::min(best.w, cap);
          for (const std::uint32_t q : active_) {
            const double inner = inner_dist(ancestor, X_[q], Y_[q], Z_[q]);
            if (inner * inner < bound) return false;
          }
          return true;
        },
        [&](std::int32_t id, float box) {
          if (node_component_[id] == c) return true;
          const double bound = std::min(best.w, cap);
          return std::max(leaf_lower, node_min_core_[id]) >= bound || box > float_bound(bound);
        },
        [&](std::int32_t id) {
          scan_for_active(id, c, cap, lanes, best);
          return false;
        });
    for (std::uint32_t q : active_) lower_[q] = std::max(lower_[q], std::min(best.w, cap));
  }

  // The active queries of one leaf against the points of node `id`.
  void scan_for_active(std::int32_t id, std::uint32_t c, double cap, [[maybe_unused]] bool lanes, Candidate& best) {
    const auto& nd = nodes_[id];
#ifdef PSA_HAVE_X86_SIMD
    if (lanes) {
      mst_scan_leaf_avx512(lanes_, X_.data(), Y_.data(), Z_.data(), core2f_.data(), core2_.data(), component_.data(),
                           nd.begin, nd.end, best);
      return;
    }
#endif
    for (std::uint32_t q : active_) {
      if (std::max({lower_[q], node_min_core_[id], box_dist2(nd, X_[q], Y_[q], Z_[q])}) >= std::min(best.w, cap)) continue;
      scan_points(q, nd, c, best);
    }
  }

  // Loads the active queries into the SIMD lanes when the AVX-512 scan applies. It checks every active query
  // against every point (the scalar scan skips queries by their bounds), so it is used in the exact mode only,
  // where that cannot change the result.
  bool load_lanes([[maybe_unused]] std::uint32_t c) {
#ifdef PSA_HAVE_X86_SIMD
    if (!(simd_ && !approximate_ && active_.size() <= 16)) return false;
    lanes_.count = static_cast<std::uint32_t>(active_.size()), lanes_.component = c;
    for (std::uint32_t a = 0; a < lanes_.count; ++a) {
      const std::uint32_t q = active_[a];
      lanes_.x[a] = X_[q], lanes_.y[a] = Y_[q], lanes_.z[a] = Z_[q], lanes_.core[a] = core2f_[q];
      lanes_.slot[a] = q;
    }
    for (std::uint32_t a = lanes_.count; a < 16; ++a) lanes_.x[a] = lanes_.y[a] = lanes_.z[a] = lanes_.core[a] = 0;
    return true;
#else
    return false;
#endif
  }

  // The hdbscan library's approx_min_span_tree: a leaf's bound (the largest candidate weight of its points'
  // components) is kept into the next rounds, where it can prune the true lightest edge of a merged component;
  // bounds are reset only when a round joins nothing.
  void keep_stale_bounds() {
    for (std::size_t node = 0; node < nodes_.size(); ++node) {
      if (!nodes_[node].leaf()) continue;
      double largest = 0;
      for (std::uint32_t q = nodes_[node].begin; q < nodes_[node].end; ++q) largest = std::max(largest, best_[component_[q]].w);
      stale_bound_[node] = std::min(stale_bound_[node], largest);
    }
  }

  // Joins every component along its lightest edge; the number of edges added.
  std::uint32_t join_components(std::vector<MstEdge>& edges) {
    std::uint32_t added = 0;
    for (std::uint32_t c = 0; c < points_; ++c) {
      if (component_[c] != c || best_[c].w == kInf) continue;
      if (uf_.unite(best_[c].a, best_[c].b)) {
        edges.push_back({best_[c].a, best_[c].b, best_[c].w});
        ++added;
      }
    }
    return added;
  }

  const std::vector<KdTree3::Node>& nodes_;
  const std::vector<float>&X_, &Y_, &Z_;  // tree-slot coordinates
  const std::vector<double>& core2_;     // squared core distance per tree slot
  const std::vector<float> core2f_;      // float copies, for the SIMD scans' prefilter
  std::vector<std::uint32_t>& knn_id_;   // k neighbours per slot; each list compacted to its open entries first
  const std::uint32_t k_, points_;
  const bool approximate_;
  HdbscanResult& stats_;
  bool simd_ = false;

  UnionFind uf_;
  std::vector<std::uint32_t> component_;      // per slot, this round
  std::vector<std::int64_t> node_component_;  // per node: the component of all its points, or -1
  std::vector<Candidate> best_;               // per component root: its lightest edge found so far
  // lower_[q]: a lower bound on q's lightest edge to another component. A search bounded by B either finds
  // q's exact minimum (< B) or proves it is >= B; components only grow, so the bound stays valid in later
  // rounds and lets most interior points skip their search entirely.
  std::vector<double> lower_;
  std::vector<std::uint32_t> open_neighbours_;  // per slot: kNN entries still outside its component (listed first)
  std::vector<double> node_min_core_, node_min_lower_;
  std::vector<double> stale_bound_;  // approximate mode only: per leaf, the bound from past rounds
  std::vector<std::int32_t> leaf_of_;  // per slot: its leaf
  std::vector<std::uint32_t> active_;  // the queries of the leaf being searched
  NodeStack probe_, query_stack_;
  DistanceNodeStack climb_stack_;
#ifdef PSA_HAVE_X86_SIMD
  MstLanes lanes_;
#endif
};

void check_input(const float* xyz, std::size_t n) {
  for (std::size_t i = 0; i < 3 * n; ++i)
    if (!std::isfinite(xyz[i]))
      throw Error("HDBSCAN input point " + std::to_string(i / 3) + " has a non-finite coordinate (NaN/Inf rows must "
                  "be removed before clustering)");
  if (n >= std::numeric_limits<std::uint32_t>::max()) throw Error("too many points for HDBSCAN: " + std::to_string(n));
}

// Tree-slot edges with squared weights -> input indices and distances, sorted; core distances per input point.
void to_input_order(const KdTree3& tree, const std::vector<double>& core2, std::vector<MstEdge>& edges, HdbscanResult& res) {
  const auto& index = tree.index();
  for (auto& e : edges) {
    e.a = index[e.a], e.b = index[e.b];
    e.weight = std::sqrt(e.weight);
  }
  sort_edges(edges);
  for (std::size_t q = 0; q < core2.size(); ++q) res.core_distance[index[q]] = std::sqrt(core2[q]);
}

void count_clusters(HdbscanResult& res) {
  for (auto l : res.labels) res.num_clusters = std::max(res.num_clusters, l + 1);
  res.cluster_sizes.assign(res.num_clusters, 0);
  for (auto l : res.labels)
    if (l >= 0) ++res.cluster_sizes[l];
}

}  // namespace

HdbscanResult hdbscan(const float* xyz, std::size_t n, const HdbscanParams& params) {
  params.validate();
  check_input(xyz, n);
  HdbscanResult res;
  res.labels.assign(n, -1);
  res.core_distance.assign(n, 0.0);
  if (n == 0) return res;

  // 1. Core distances: k = min_samples other points, i.e. min_samples + 1 with the point itself.
  auto t0 = Clock::now();
  const KdTree3 tree(xyz, static_cast<std::uint32_t>(n), static_cast<std::uint32_t>(params.leaf_size));
  const int k = static_cast<int>(std::min<std::size_t>(params.effective_min_samples() + 1, n));
  std::vector<double> core2;  // squared core distance per tree slot
  std::vector<std::uint32_t> knn_id;
  tree.all_knn_ids(k, core2, knn_id, params.simd ? KdTree3::KnnKernel::automatic : KdTree3::KnnKernel::portable);
  res.ms_knn = ms_since(t0);

  // 2. The exact minimum spanning tree of the mutual-reachability graph.
  t0 = Clock::now();
  std::vector<MstEdge> edges = BoruvkaMst(tree, core2, knn_id, k, params, res).run();
  to_input_order(tree, core2, edges, res);
  res.ms_mst = ms_since(t0);

  // 3. Hierarchy, condensed tree, selection and labels.
  t0 = Clock::now();
  res.labels = labels_from_mst(edges, n, params);
  res.mst = std::move(edges);
  count_clusters(res);
  res.ms_tree = ms_since(t0);
  return res;
}

HdbscanResult hdbscan(const PointCloud& cloud, const std::vector<std::uint32_t>& subset, const HdbscanParams& params) {
  std::vector<float> xyz(3 * subset.size());
  for (std::size_t k = 0; k < subset.size(); ++k) {
    const std::uint32_t i = subset[k];
    if (i >= cloud.size())
      throw Error("subset index " + std::to_string(i) + " outside the cloud's " + std::to_string(cloud.size()) + " points");
    if (!std::isfinite(cloud.x[i]) || !std::isfinite(cloud.y[i]) || !std::isfinite(cloud.z[i]))
      throw Error("point " + std::to_string(i) + " of the cloud has a non-finite coordinate (NaN/Inf rows must be "
                  "removed before clustering)");
    xyz[3 * k] = cloud.x[i], xyz[3 * k + 1] = cloud.y[i], xyz[3 * k + 2] = cloud.z[i];
  }
  return hdbscan(xyz.data(), subset.size(), params);
}

}  // namespace psa::preprocess
