// Core distances and the exact mutual-reachability minimum spanning tree (Boruvka over a KD-tree).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>

#include "psa/common/error.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/kdtree.hpp"
#include "psa/preprocess/cluster/union_find.hpp"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

namespace psa::preprocess {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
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

#if defined(__x86_64__) && defined(__GNUC__)
#define PSA_HAVE_AVX512_MST 1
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
  __m512 filter = _mm512_set1_ps(KdTree3::float_bound(bc.w));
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
        filter = _mm512_set1_ps(KdTree3::float_bound(bc.w));
      }
    }
  }
}
#pragma GCC diagnostic pop
#endif

}  // namespace

HdbscanResult hdbscan(const float* xyz, std::size_t n, const HdbscanParams& params) {
  params.validate();
  for (std::size_t i = 0; i < 3 * n; ++i)
    if (!std::isfinite(xyz[i]))
      throw Error("HDBSCAN input point " + std::to_string(i / 3) + " has a non-finite coordinate (NaN/Inf rows must "
                  "be removed before clustering)");
  if (n >= std::numeric_limits<std::uint32_t>::max()) throw Error("too many points for HDBSCAN: " + std::to_string(n));
  HdbscanResult res;
  res.labels.assign(n, -1);
  res.core_distance.assign(n, 0.0);
  if (n == 0) return res;
  const auto N = static_cast<std::uint32_t>(n);

  // 1. Core distances: k = min_samples other points, i.e. min_samples + 1 with the point itself.
  auto t0 = Clock::now();
  KdTree3 tree(xyz, N, static_cast<std::uint32_t>(params.leaf_size));
  const int K = static_cast<int>(std::min<std::size_t>(params.effective_min_samples() + 1, n));
  std::vector<double> core2;  // squared core distance per tree slot
  std::vector<std::uint32_t> knn_id;
  tree.all_knn_ids(K, core2, knn_id, params.simd ? KdTree3::KnnKernel::automatic : KdTree3::KnnKernel::portable);
  res.ms_knn = ms_since(t0);

  // 2. Boruvka on the complete mutual-reachability graph.
  t0 = Clock::now();
  const auto& nodes = tree.nodes();
  const auto& X = tree.x();
  const auto& Y = tree.y();
  const auto& Z = tree.z();
  std::vector<double> node_min_core(nodes.size(), kInf);
  for (std::size_t k = nodes.size(); k-- > 0;) {  // children have larger ids than parents
    const auto& nd = nodes[k];
    if (nd.leaf()) {
      for (std::uint32_t i = nd.begin; i < nd.end; ++i) node_min_core[k] = std::min(node_min_core[k], core2[i]);
    } else {
      node_min_core[k] = std::min(node_min_core[nd.left], node_min_core[nd.right]);
    }
  }
  // Float copies of the squared core distances, for the SIMD leaf scans' prefilter.
  std::vector<float> core2f(core2.begin(), core2.end());
#ifdef PSA_HAVE_AVX512_MST
  const bool simd_mst = params.simd && KdTree3::avx512_available();
  MstLanes mst_lanes;
#endif
  std::vector<std::int32_t> leaf_of(N);  // per tree slot: its leaf
  for (std::size_t k = 0; k < nodes.size(); ++k)
    if (nodes[k].leaf())
      for (std::uint32_t i = nodes[k].begin; i < nodes[k].end; ++i) leaf_of[i] = static_cast<std::int32_t>(k);
  UnionFind uf(N);
  std::vector<std::uint32_t> comp(N);
  std::vector<std::int64_t> node_comp(nodes.size());
  std::vector<Candidate> best(N);
  // lower[q]: a lower bound on q's lightest edge to another component. A search bounded by B either finds
  // q's exact minimum (< B) or proves it is >= B; components only grow, so the bound stays valid in later
  // rounds and lets most interior points skip their search entirely.
  std::vector<double> lower(core2);
  std::vector<std::uint32_t> open_neighbours(N, static_cast<std::uint32_t>(K));  // per point: kNN entries still
                                                                                // outside its component (first)
  NodeStack probe, query_stack;
  DistanceNodeStack fstack;
  std::vector<double> node_min_lower(nodes.size());  // per node: smallest lower[] of its points
  const bool approximate = params.approximate_mst;
  std::vector<double> stale_bound(nodes.size(), kInf);  // approximate mode only: per leaf, bound from past rounds
  bool bounds_reset = false;
  std::vector<MstEdge> edges;
  edges.reserve(N - 1);
  std::uint32_t components = N;
  while (components > 1) {
    ++res.boruvka_rounds;
    for (std::uint32_t q = 0; q < N; ++q) comp[q] = uf.find(q);
    // A node whose points all share one component can be skipped by queries from that component.
    for (std::size_t k = nodes.size(); k-- > 0;) {
      const auto& nd = nodes[k];
      if (nd.leaf()) {
        std::int64_t c = comp[nd.begin];
        for (std::uint32_t i = nd.begin + 1; i < nd.end && c >= 0; ++i)
          if (comp[i] != c) c = -1;
        node_comp[k] = c;
      } else {
        node_comp[k] = node_comp[nd.left] == node_comp[nd.right] ? node_comp[nd.left] : -1;
      }
    }
    for (std::uint32_t q = 0; q < N; ++q) best[q] = Candidate{};
    // Cheap first bounds from the k-nearest-neighbour lists. A kNN edge (q, r) weighs max(core q, core r): its
    // length is at most core q, the k-th distance. So q's best one is its open neighbour of smallest core
    // distance. Neighbours found in q's own component stay there for good, so they are dropped from q's list
    // (a branch-free compaction: which ones go is unpredictable) and later rounds only look at the few left.
    // Every edge at q weighs at least core(q): once the component's bound is there, q has nothing to offer
    // (its list is then cleaned in a later round).
    for (std::uint32_t q = 0; q < N; ++q) {
      Candidate& bc = best[comp[q]];
      const double cq = core2[q];
      if (!(bc.w > cq)) continue;
      const std::uint32_t own = comp[q];
      std::uint32_t* ids = &knn_id[std::size_t{q} * K];
      const std::uint32_t m = open_neighbours[q];
      std::uint32_t kept = 0, best_r = 0;
      double best_core = kInf;
      for (std::uint32_t j = 0; j < m; ++j) {
        const std::uint32_t r = ids[j];
        const bool open = comp[r] != own;
        ids[kept] = r;
        kept += open;
        const double cr = open ? core2[r] : kInf;
        const bool better = cr < best_core;
        best_core = better ? cr : best_core;
        best_r = better ? r : best_r;
      }
      open_neighbours[q] = kept;
      const double w = std::max(cq, best_core);
      if (w < bc.w) bc = {w, q, best_r};
    }
    // Per-point search, used for leaves whose points belong to several components.
    // `cap` is +inf except in the approximate mode, where it is the query leaf's stale bound from earlier rounds.
    auto search_point = [&](std::uint32_t q, double cap) {
      const std::uint32_t c = comp[q];
      Candidate& bc = best[c];
      if (lower[q] >= std::min(bc.w, cap)) return;  // every edge at q weighs at least core(q) and lower[q]
      ++res.boruvka_searches;
      const double qx = X[q], qy = Y[q], qz = Z[q];
      auto scan_leaf = [&](const KdTree3::Node& nd) {
        for (std::uint32_t i = nd.begin; i < nd.end; ++i) {
          if (comp[i] == c) continue;
          const double w = std::max({core2[q], core2[i], squared_distance(qx, qy, qz, X[i], Y[i], Z[i])});
          if (w < bc.w) bc = {w, q, i};
        }
      };
      // Start at q's own leaf and climb, searching each sibling subtree; stop once the ball of the current
      // bound around q lies inside the ancestor's box (nothing outside it can be lighter). Nearby edges are
      // found first, so the bound shrinks before the far parts of the tree are looked at.
      const std::int32_t leaf = leaf_of[q];
      if (node_comp[leaf] != c) scan_leaf(nodes[leaf]);
      const KdTree3::FloatBox qbox = KdTree3::float_box(X[q], Y[q], Z[q]);
      climb_from_leaf(
          nodes, leaf, qbox, fstack,
          [&](const KdTree3::Node& A) {
            const double in = KdTree3::inner_dist(A, qx, qy, qz);
            return in * in >= std::min(bc.w, cap);
          },
          [&](std::int32_t id, float box) {
            if (node_comp[id] == c) return true;
            // Float box distances are pruned against the bound widened by their error margin.
            const double B = std::min(bc.w, cap);
            return std::max(lower[q], node_min_core[id]) >= B || box > KdTree3::float_bound(B);
          },
          [&](std::int32_t id) {
            scan_leaf(nodes[id]);
            return false;
          });
      lower[q] = std::max(lower[q], std::min(bc.w, cap));
    };
    // Whole query subtrees are skipped first: a subtree of one component c is dropped when the smallest lower
    // bound of its points, or the absence of any other-component node within best[c] of its box, proves that
    // none of its points has an edge lighter than best[c]. Interior parts of large components go at once.
    for (std::size_t k = nodes.size(); k-- > 0;) {
      const auto& nd = nodes[k];
      if (nd.leaf()) {
        double m = kInf;
        for (std::uint32_t i = nd.begin; i < nd.end; ++i) m = std::min(m, lower[i]);
        node_min_lower[k] = m;
      } else {
        node_min_lower[k] = std::min(node_min_lower[nd.left], node_min_lower[nd.right]);
      }
    }
    auto may_improve = [&](std::int32_t qn, std::uint32_t c) {
      const auto& Q = nodes[qn];
      const double bound = best[c].w, q_lb = node_min_lower[qn];
      if (q_lb >= bound) return false;
      probe.clear();
      probe.push_back(0);
      while (!probe.empty()) {
        const std::int32_t id = probe.back();
        probe.pop_back();
        if (node_comp[id] == c) continue;
        const auto& nd = nodes[id];
        if (std::max({q_lb, node_min_core[id], KdTree3::box_box_dist2(nd, Q)}) >= bound) continue;
        if (nd.leaf()) return true;
        probe.push_back(nd.right);
        probe.push_back(nd.left);
      }
      return false;
    };
    std::vector<std::uint32_t> active;
    query_stack.clear();
    query_stack.push_back(0);
    while (!query_stack.empty()) {
      const std::int32_t li = query_stack.back();
      query_stack.pop_back();
      const auto& L = nodes[li];
      if (!L.leaf()) {
        if (node_comp[li] >= 0 && !may_improve(li, static_cast<std::uint32_t>(node_comp[li]))) continue;
        query_stack.push_back(L.right);  // left first: leaves in tree order, as bounds tighten along it
        query_stack.push_back(L.left);
        continue;
      }
      const double cap = approximate ? stale_bound[li] : kInf;
      if (node_comp[li] < 0) {
        for (std::uint32_t q = L.begin; q < L.end; ++q) search_point(q, cap);
        continue;
      }
      // Leaves whose points all belong to one component search together: one traversal with the leaf's box
      // and the smallest lower bound of its active points prunes whole subtrees for all of them at once.
      const auto c = static_cast<std::uint32_t>(node_comp[li]);
      Candidate& bc = best[c];
      active.clear();
      double leaf_lb = kInf;
      for (std::uint32_t q = L.begin; q < L.end; ++q)
        if (lower[q] < std::min(bc.w, cap)) active.push_back(q), leaf_lb = std::min(leaf_lb, lower[q]);
      if (active.empty()) continue;
      res.boruvka_searches += active.size();
#ifdef PSA_HAVE_AVX512_MST
      // The SIMD scan checks every active query against every point (the scalar one skips queries by their
      // bounds), so it is used in the exact mode only, where that cannot change the result.
      const bool lanes = simd_mst && !approximate && active.size() <= 16;
      if (lanes) {
        mst_lanes.count = static_cast<std::uint32_t>(active.size()), mst_lanes.component = c;
        for (std::uint32_t a = 0; a < mst_lanes.count; ++a) {
          const std::uint32_t q = active[a];
          mst_lanes.x[a] = X[q], mst_lanes.y[a] = Y[q], mst_lanes.z[a] = Z[q], mst_lanes.core[a] = core2f[q];
          mst_lanes.slot[a] = q;
        }
        for (std::uint32_t a = mst_lanes.count; a < 16; ++a)
          mst_lanes.x[a] = mst_lanes.y[a] = mst_lanes.z[a] = mst_lanes.core[a] = 0;
      }
#endif
      auto scan_leaf = [&](std::int32_t id) {
        const auto& nd = nodes[id];
#ifdef PSA_HAVE_AVX512_MST
        if (lanes) {
          mst_scan_leaf_avx512(mst_lanes, X.data(), Y.data(), Z.data(), core2f.data(), core2.data(), comp.data(),
                               nd.begin, nd.end, bc);
          return;
        }
#endif
        for (std::uint32_t q : active) {
          const double qx = X[q], qy = Y[q], qz = Z[q];
          if (std::max({lower[q], node_min_core[id], KdTree3::box_dist2(nd, qx, qy, qz)}) >= std::min(bc.w, cap))
            continue;
          for (std::uint32_t i = nd.begin; i < nd.end; ++i) {
            if (comp[i] == c) continue;
            const double w = std::max({core2[q], core2[i], squared_distance(qx, qy, qz, X[i], Y[i], Z[i])});
            if (w < bc.w) bc = {w, q, i};
          }
        }
      };
      // As for single points: climb from the leaf, searching sibling subtrees, until every active query's
      // ball of the current bound lies inside the ancestor's box. (The leaf itself is all component c.)
      const KdTree3::FloatBox Lbox = KdTree3::float_box(L);
      climb_from_leaf(
          nodes, li, Lbox, fstack,
          [&](const KdTree3::Node& A) {
            const double B = std::min(bc.w, cap);
            for (const std::uint32_t q : active) {
              const double in = KdTree3::inner_dist(A, X[q], Y[q], Z[q]);
              if (in * in < B) return false;
            }
            return true;
          },
          [&](std::int32_t id, float box) {
            if (node_comp[id] == c) return true;
            const double B = std::min(bc.w, cap);
            return std::max(leaf_lb, node_min_core[id]) >= B || box > KdTree3::float_bound(B);
          },
          [&](std::int32_t id) {
            scan_leaf(id);
            return false;
          });
      for (std::uint32_t q : active) lower[q] = std::max(lower[q], std::min(bc.w, cap));
    }
    if (approximate) {
      // The hdbscan library's approx_min_span_tree: a node's bound (the largest candidate weight of its points'
      // components) is kept into the next rounds, where it can prune the true lightest edge of a merged
      // component; bounds are reset only when a round joins nothing.
      for (std::size_t k = 0; k < nodes.size(); ++k) {
        if (!nodes[k].leaf()) continue;
        double b = 0;
        for (std::uint32_t q = nodes[k].begin; q < nodes[k].end; ++q) b = std::max(b, best[comp[q]].w);
        stale_bound[k] = std::min(stale_bound[k], b);
      }
    }
    std::uint32_t added = 0;
    for (std::uint32_t c = 0; c < N; ++c) {
      if (comp[c] != c || best[c].w == kInf) continue;
      if (uf.unite(best[c].a, best[c].b)) {
        edges.push_back({best[c].a, best[c].b, best[c].w});
        --components;
        ++added;
      }
    }
    if (added == 0 && approximate && !bounds_reset) {
      std::fill(stale_bound.begin(), stale_bound.end(), kInf);
      bounds_reset = true;
      continue;
    }
    if (added == 0) throw Error("internal error: Boruvka made no progress");
    bounds_reset = false;
  }
  // Back to input indices and distances.
  const auto& index = tree.index();
  for (auto& e : edges) {
    e.a = index[e.a], e.b = index[e.b];
    e.weight = std::sqrt(e.weight);
  }
  sort_edges(edges);
  for (std::uint32_t q = 0; q < N; ++q) res.core_distance[index[q]] = std::sqrt(core2[q]);
  res.ms_mst = ms_since(t0);

  // 3. Hierarchy, condensed tree, selection and labels.
  t0 = Clock::now();
  res.labels = labels_from_mst(edges, n, params);
  res.mst = std::move(edges);
  for (auto l : res.labels) res.num_clusters = std::max(res.num_clusters, l + 1);
  res.cluster_sizes.assign(res.num_clusters, 0);
  for (auto l : res.labels)
    if (l >= 0) ++res.cluster_sizes[l];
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
