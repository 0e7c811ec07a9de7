// Core distances and the exact mutual-reachability minimum spanning tree (Boruvka over a KD-tree).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "psa/common/error.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/kdtree.hpp"
#include "psa/preprocess/cluster/union_find.hpp"

namespace psa::preprocess {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
constexpr double kInf = std::numeric_limits<double>::infinity();


struct Candidate {
  double w = kInf;  // squared mutual-reachability distance
  std::uint32_t a = 0, b = 0;
};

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
  std::vector<double> knn_d2;
  std::vector<std::uint32_t> knn_id;
  tree.all_knn(K, knn_d2, knn_id);
  std::vector<double> core2(N);  // squared core distance per tree slot
  for (std::uint32_t q = 0; q < N; ++q) core2[q] = knn_d2[std::size_t{q} * K];  // heap root = k-th distance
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
  UnionFind uf(N);
  std::vector<std::uint32_t> comp(N);
  std::vector<std::int64_t> node_comp(nodes.size());
  std::vector<Candidate> best(N);
  // lower[q]: a lower bound on q's lightest edge to another component. A search bounded by B either finds
  // q's exact minimum (< B) or proves it is >= B; components only grow, so the bound stays valid in later
  // rounds and lets most interior points skip their search entirely.
  std::vector<double> lower(core2);
  std::vector<std::int32_t> stack;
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
    // Cheap first bounds from the k-nearest-neighbour lists (those edges weigh max(core a, core b)).
    for (std::uint32_t q = 0; q < N; ++q) {
      Candidate& bc = best[comp[q]];
      for (int j = 0; j < K; ++j) {
        const std::uint32_t r = knn_id[std::size_t{q} * K + j];
        if (r == q || comp[r] == comp[q]) continue;
        const double w = std::max({core2[q], core2[r], knn_d2[std::size_t{q} * K + j]});
        if (w < bc.w) bc = {w, q, r};
      }
    }
    // Per-point search, used for leaves whose points belong to several components.
    auto search_point = [&](std::uint32_t q) {
      const std::uint32_t c = comp[q];
      Candidate& bc = best[c];
      if (lower[q] >= bc.w) return;  // every edge at q weighs at least core(q) and at least lower[q]
      ++res.boruvka_searches;
      const double qx = X[q], qy = Y[q], qz = Z[q];
      stack.clear();
      stack.push_back(0);
      while (!stack.empty()) {
        const std::int32_t id = stack.back();
        stack.pop_back();
        if (node_comp[id] == c) continue;
        const auto& nd = nodes[id];
        const double lb = std::max({core2[q], node_min_core[id], KdTree3::box_dist2(nd, qx, qy, qz)});
        if (lb >= bc.w) continue;
        if (nd.leaf()) {
          for (std::uint32_t i = nd.begin; i < nd.end; ++i) {
            if (comp[i] == c) continue;
            const double w = std::max({core2[q], core2[i], squared_distance(qx, qy, qz, X[i], Y[i], Z[i])});
            if (w < bc.w) bc = {w, q, i};
          }
          continue;
        }
        const double dl = KdTree3::box_dist2(nodes[nd.left], qx, qy, qz);
        const double dr = KdTree3::box_dist2(nodes[nd.right], qx, qy, qz);
        push_children_nearer_first(stack, nd, dl, dr);
      }
      lower[q] = bc.w;
    };
    // Leaves whose points all belong to one component search together: one traversal with the leaf's box
    // and the smallest lower bound of its active points prunes whole subtrees for all of them at once.
    std::vector<std::uint32_t> active;
    for (std::size_t li = 0; li < nodes.size(); ++li) {
      const auto& L = nodes[li];
      if (!L.leaf()) continue;
      if (node_comp[li] < 0) {
        for (std::uint32_t q = L.begin; q < L.end; ++q) search_point(q);
        continue;
      }
      const auto c = static_cast<std::uint32_t>(node_comp[li]);
      Candidate& bc = best[c];
      active.clear();
      double leaf_lb = kInf;
      for (std::uint32_t q = L.begin; q < L.end; ++q)
        if (lower[q] < bc.w) active.push_back(q), leaf_lb = std::min(leaf_lb, lower[q]);
      if (active.empty()) continue;
      res.boruvka_searches += active.size();
      stack.clear();
      stack.push_back(0);
      while (!stack.empty()) {
        const std::int32_t id = stack.back();
        stack.pop_back();
        if (node_comp[id] == c) continue;
        const auto& nd = nodes[id];
        const double lb = std::max({leaf_lb, node_min_core[id], KdTree3::box_box_dist2(nd, L)});
        if (lb >= bc.w) continue;
        if (nd.leaf()) {
          for (std::uint32_t q : active) {
            const double qx = X[q], qy = Y[q], qz = Z[q];
            if (std::max({core2[q], node_min_core[id], KdTree3::box_dist2(nd, qx, qy, qz)}) >= bc.w) continue;
            for (std::uint32_t i = nd.begin; i < nd.end; ++i) {
              if (comp[i] == c) continue;
              const double w = std::max({core2[q], core2[i], squared_distance(qx, qy, qz, X[i], Y[i], Z[i])});
              if (w < bc.w) bc = {w, q, i};
            }
          }
          continue;
        }
        const double dl = KdTree3::box_box_dist2(nodes[nd.left], L), dr = KdTree3::box_box_dist2(nodes[nd.right], L);
        push_children_nearer_first(stack, nd, dl, dr);
      }
      for (std::uint32_t q : active) lower[q] = bc.w;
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
    if (added == 0) throw Error("internal error: Boruvka made no progress");
  }
  // Back to input indices and distances.
  const auto& index = tree.index();
  for (auto& e : edges) {
    e.a = index[e.a], e.b = index[e.b];
    e.weight = std::sqrt(e.weight);
  }
  std::sort(edges.begin(), edges.end(), [](const MstEdge& l, const MstEdge& r) {
    return l.weight < r.weight || (l.weight == r.weight && (l.a < r.a || (l.a == r.a && l.b < r.b)));
  });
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
