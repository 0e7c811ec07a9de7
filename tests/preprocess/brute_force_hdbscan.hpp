#pragma once
// An independent O(n^2) HDBSCAN for the exactness tests: core distances by sorting all distances, Prim's
// algorithm on the dense mutual-reachability matrix, then a top-down split of the spanning tree: a cluster's
// tree is cut at its heaviest edges (all edges of that weight at once), giving the condensed tree directly.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <vector>

#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/kdtree.hpp"

namespace bf {

struct Result {
  std::vector<double> core;                 // per point, m
  std::vector<double> mst_weights;          // ascending
  std::vector<std::int32_t> labels;
};

inline Result hdbscan(const std::vector<float>& xyz, const psa::preprocess::HdbscanParams& P) {
  const std::size_t n = xyz.size() / 3;
  Result r;
  r.labels.assign(n, -1);
  if (n == 0) return r;
  auto d2 = [&](std::size_t a, std::size_t b) {
    return psa::preprocess::squared_distance(xyz[3 * a], xyz[3 * a + 1], xyz[3 * a + 2], xyz[3 * b], xyz[3 * b + 1],
                                             xyz[3 * b + 2]);
  };
  const std::size_t k = std::min<std::size_t>(P.effective_min_samples(), n - 1);
  std::vector<double> core2(n);
  for (std::size_t a = 0; a < n; ++a) {
    std::vector<double> ds;
    for (std::size_t b = 0; b < n; ++b) ds.push_back(d2(a, b));  // includes itself (0)
    std::sort(ds.begin(), ds.end());
    core2[a] = ds[k];
  }
  for (double c : core2) r.core.push_back(std::sqrt(c));
  if (n < 2) return r;
  // Prim on the dense graph.
  std::vector<double> key(n, std::numeric_limits<double>::infinity());
  std::vector<std::size_t> from(n, 0);
  std::vector<char> in(n, 0);
  struct E { std::size_t a, b; double w; };
  std::vector<E> mst;
  key[0] = 0;
  for (std::size_t it = 0; it < n; ++it) {
    std::size_t u = n;
    for (std::size_t v = 0; v < n; ++v)
      if (!in[v] && (u == n || key[v] < key[u])) u = v;
    in[u] = 1;
    if (it > 0) mst.push_back({from[u], u, std::sqrt(key[u])});
    for (std::size_t v = 0; v < n; ++v) {
      if (in[v]) continue;
      const double w = std::max({core2[u], core2[v], d2(u, v)});
      if (w < key[v]) key[v] = w, from[v] = u;
    }
  }
  for (auto& e : mst) r.mst_weights.push_back(e.w);
  std::sort(r.mst_weights.begin(), r.mst_weights.end());

  // Condensed tree by recursive splitting of edge sets.
  struct Cl { int parent; double birth; double stab = 0; std::size_t size; std::vector<int> kids; };
  std::vector<Cl> cls;
  std::vector<int> fell(n, 0);
  const std::size_t mcs = P.min_cluster_size;
  std::function<void(std::vector<std::size_t>, std::vector<E>, int)> split =
      [&](std::vector<std::size_t> pts, std::vector<E> es, int cl) {
        if (es.empty()) {  // a single point
          for (auto p : pts) fell[p] = cl, cls[cl].stab += 0;
          return;
        }
        double wmax = 0;
        for (auto& e : es) wmax = std::max(wmax, e.w);
        const double lambda = 1.0 / std::max(wmax, 1e-12);
        // Components after removing every edge of weight wmax.
        std::map<std::size_t, std::size_t> par;
        for (auto p : pts) par[p] = p;
        std::function<std::size_t(std::size_t)> f = [&](std::size_t x) { return par[x] == x ? x : par[x] = f(par[x]); };
        for (auto& e : es)
          if (e.w < wmax) par[f(e.a)] = f(e.b);
        std::map<std::size_t, std::vector<std::size_t>> comp;
        for (auto p : pts) comp[f(p)].push_back(p);
        std::map<std::size_t, std::vector<E>> ce;
        for (auto& e : es)
          if (e.w < wmax) ce[f(e.a)].push_back(e);
        std::size_t big = 0;
        for (auto& [root, v] : comp) big += v.size() >= mcs;
        for (auto& [root, v] : comp) {
          if (v.size() < mcs) {
            for (auto p : v) fell[p] = cl, cls[cl].stab += lambda - cls[cl].birth;
          } else if (big == 1) {
            split(v, ce[root], cl);
          } else {
            cls.push_back({cl, lambda, 0, v.size(), {}});
            const int id = static_cast<int>(cls.size()) - 1;
            cls[cl].kids.push_back(id);
            cls[cl].stab += v.size() * (lambda - cls[cl].birth);
            split(v, ce[root], id);
          }
        }
      };
  cls.push_back({-1, 0.0, 0, n, {}});
  std::vector<std::size_t> all(n);
  for (std::size_t i = 0; i < n; ++i) all[i] = i;
  split(all, mst, 0);

  // EOM / leaf, then epsilon, as the hdbscan library defines them.
  const std::size_t C = cls.size();
  std::vector<char> sel(C, 0);
  std::function<void(int)> clear_below = [&](int c) {
    for (int k2 : cls[c].kids) sel[k2] = 0, clear_below(k2);
  };
  const std::size_t maxs = P.max_cluster_size > 0 ? P.max_cluster_size : std::numeric_limits<std::size_t>::max();
  const std::size_t first = P.allow_single_cluster ? 0 : 1;
  if (P.cluster_selection_method == "eom") {
    std::vector<double> st(C);
    for (std::size_t c = 0; c < C; ++c) st[c] = cls[c].stab;
    for (std::size_t c = C; c-- > first;) {
      double sub = 0;
      for (int k2 : cls[c].kids) sub += st[k2];
      if (sub > st[c] || cls[c].size > maxs) sel[c] = 0, st[c] = sub;
      else sel[c] = 1, clear_below(static_cast<int>(c));
    }
  } else {
    for (std::size_t c = first; c < C; ++c) sel[c] = cls[c].kids.empty();
    if (C == 1 && P.allow_single_cluster) sel[0] = 1;
  }
  if (P.cluster_selection_epsilon > 0 && !(sel[0] && std::count(sel.begin(), sel.end(), 1) == 1)) {
    std::set<int> result, processed;
    for (std::size_t c = 1; c < C; ++c) {
      if (!sel[c]) continue;
      if (1.0 / cls[c].birth >= P.cluster_selection_epsilon) { result.insert(static_cast<int>(c)); continue; }
      if (processed.count(static_cast<int>(c))) continue;
      int v = static_cast<int>(c);
      while (true) {
        int p = cls[v].parent;
        if (p == 0) { if (P.allow_single_cluster) v = 0; break; }
        v = p;
        if (1.0 / cls[v].birth > P.cluster_selection_epsilon) break;
      }
      result.insert(v);
      std::function<void(int)> mark = [&](int u) { for (int k2 : cls[u].kids) processed.insert(k2), mark(k2); };
      mark(v);
    }
    if (sel[0]) result.insert(0);
    std::fill(sel.begin(), sel.end(), 0);
    for (int c : result) sel[c] = 1;
  }
  for (std::size_t i = 0; i < n; ++i) {
    int c = fell[i];
    while (c >= 0 && !sel[c]) c = cls[c].parent;
    r.labels[i] = c;
  }
  return r;
}

// True if two labelings are the same partition (noise must match noise).
inline bool same_partition(const std::vector<std::int32_t>& a, const std::vector<std::int32_t>& b) {
  if (a.size() != b.size()) return false;
  std::map<std::int32_t, std::int32_t> ab, ba;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if ((a[i] < 0) != (b[i] < 0)) return false;
    if (a[i] < 0) continue;
    auto [it, fresh] = ab.emplace(a[i], b[i]);
    if (!fresh && it->second != b[i]) return false;
    auto [jt, fresh2] = ba.emplace(b[i], a[i]);
    if (!fresh2 && jt->second != a[i]) return false;
  }
  return true;
}

}  // namespace bf
