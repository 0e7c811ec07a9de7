// From the mutual-reachability MST to labels: single-linkage hierarchy with equal heights merged in one
// step, condensed tree, stabilities, eom/leaf selection, the epsilon merge and labelling.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "psa/common/error.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/union_find.hpp"

namespace psa::preprocess {
namespace {

// Merge heights of exactly 0 (duplicate points) would give lambda = inf; clamping keeps stabilities finite.
constexpr double kMinDistance = 1e-12;

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

// The single-linkage hierarchy as flat arrays: nodes 0..n-1 are the points, later nodes the merges. Children
// are singly linked lists in insertion order (every node has one parent), so building it allocates nothing per
// node.
struct Hierarchy {
  std::vector<double> distance;              // merge height (0 for points)
  std::vector<std::uint32_t> size;           // points below
  std::vector<std::uint32_t> first_child, last_child, next_sibling;  // kNone when absent

  explicit Hierarchy(std::size_t n) : distance(n, 0.0), size(n, 1), first_child(n, kNone), last_child(n, kNone),
                                      next_sibling(n, kNone) {}
  std::uint32_t add(double d) {
    distance.push_back(d), size.push_back(0);
    first_child.push_back(kNone), last_child.push_back(kNone), next_sibling.push_back(kNone);
    return static_cast<std::uint32_t>(distance.size() - 1);
  }
  void add_child(std::uint32_t parent, std::uint32_t child) {
    if (last_child[parent] == kNone) first_child[parent] = child;
    else next_sibling[last_child[parent]] = child;
    last_child[parent] = child;
    size[parent] += size[child];
  }
  bool is_point(std::uint32_t v) const { return first_child[v] == kNone; }
};

struct Cluster {
  std::int32_t parent = -1;    // condensed-tree parent cluster; -1 for the root
  double birth_lambda = 0;     // lambda at which it appeared (0 for the root)
  double stability = 0;
  std::uint32_t size = 0;      // points at birth
  std::vector<std::int32_t> children;
};

}  // namespace

std::vector<std::int32_t> labels_from_mst(std::vector<MstEdge> mst, std::size_t n, const HdbscanParams& P) {
  P.validate();
  std::vector<std::int32_t> labels(n, -1);
  if (n < 2) return labels;
  if (mst.size() != n - 1)
    throw Error("spanning tree has " + std::to_string(mst.size()) + " edges, expected " + std::to_string(n - 1));
  const auto by_weight = [](const MstEdge& a, const MstEdge& b) { return a.weight < b.weight; };
  if (!std::is_sorted(mst.begin(), mst.end(), by_weight)) std::sort(mst.begin(), mst.end(), by_weight);

  // 1. Hierarchy: points are nodes 0..n-1; each level of equal weight creates one node per merged component.
  Hierarchy H(n);
  for (auto* v : {&H.first_child, &H.last_child, &H.next_sibling}) v->reserve(2 * n);
  H.distance.reserve(2 * n), H.size.reserve(2 * n);
  UnionFind uf(static_cast<std::uint32_t>(n));
  std::vector<std::uint32_t> node_of_root(n);
  std::iota(node_of_root.begin(), node_of_root.end(), 0u);
  std::vector<std::uint32_t> old_a, old_b, seen_level(2 * n, std::numeric_limits<std::uint32_t>::max());
  std::vector<std::int64_t> new_node_of_root(n, -1);
  std::vector<std::uint32_t> touched_roots;
  std::uint32_t level = 0;
  for (std::size_t g = 0; g < mst.size(); ++level) {
    std::size_t h = g;
    while (h < mst.size() && mst[h].weight == mst[g].weight) ++h;
    old_a.clear(), old_b.clear();
    for (std::size_t e = g; e < h; ++e) {
      if (mst[e].a >= n || mst[e].b >= n) throw Error("spanning tree edge refers to a point outside 0.." + std::to_string(n - 1));
      old_a.push_back(node_of_root[uf.find(mst[e].a)]);
      old_b.push_back(node_of_root[uf.find(mst[e].b)]);
    }
    for (std::size_t e = g; e < h; ++e)
      if (!uf.unite(mst[e].a, mst[e].b)) throw Error("the given edges contain a cycle: not a spanning tree");
    touched_roots.clear();
    for (std::size_t e = g; e < h; ++e) {
      const std::uint32_t r = uf.find(mst[e].a);
      if (new_node_of_root[r] < 0) {
        new_node_of_root[r] = H.add(std::max(mst[g].weight, kMinDistance));
        touched_roots.push_back(r);
      }
      const auto parent = static_cast<std::uint32_t>(new_node_of_root[r]);
      for (std::uint32_t child : {old_a[e - g], old_b[e - g]}) {
        if (seen_level[child] == level) continue;
        seen_level[child] = level;
        H.add_child(parent, child);
      }
    }
    for (std::uint32_t r : touched_roots) {
      node_of_root[r] = static_cast<std::uint32_t>(new_node_of_root[r]);
      new_node_of_root[r] = -1;
    }
    g = h;
  }
  const std::uint32_t root = node_of_root[uf.find(0)];

  // 2. Condensed tree, top-down. A split with >= 2 children of min_cluster_size points makes new clusters;
  //    smaller children's points fall out of the current cluster at that lambda.
  const auto mcs = static_cast<std::uint32_t>(P.min_cluster_size);
  std::vector<Cluster> clusters(1);
  clusters[0].size = H.size[root];
  std::vector<std::int32_t> fell_from(n, 0);     // cluster each point fell out of
  std::vector<std::pair<std::uint32_t, std::int32_t>> work{{root, 0}};
  std::vector<std::uint32_t> sub;
  auto fall_out = [&](std::uint32_t node, std::int32_t cl, double lambda) {
    sub.assign(1, node);
    while (!sub.empty()) {
      const std::uint32_t v = sub.back();
      sub.pop_back();
      if (H.is_point(v)) {
        fell_from[v] = cl;
        clusters[cl].stability += lambda - clusters[cl].birth_lambda;
      } else {
        for (std::uint32_t c = H.first_child[v]; c != kNone; c = H.next_sibling[c]) sub.push_back(c);
      }
    }
  };
  while (!work.empty()) {
    auto [node, cl] = work.back();
    work.pop_back();
    if (H.is_point(node)) {  // a lone point reached as the continuation of a cluster (min_cluster_size 1)
      fall_out(node, cl, clusters[cl].birth_lambda);
      continue;
    }
    const double lambda = 1.0 / H.distance[node];
    std::uint32_t big = 0;
    for (std::uint32_t c = H.first_child[node]; c != kNone; c = H.next_sibling[c]) big += H.size[c] >= mcs;
    for (std::uint32_t c = H.first_child[node]; c != kNone; c = H.next_sibling[c]) {
      if (H.size[c] < mcs) {
        fall_out(c, cl, lambda);
      } else if (big == 1) {
        work.push_back({c, cl});
      } else {
        const auto id = static_cast<std::int32_t>(clusters.size());
        Cluster nc;
        nc.parent = cl;
        nc.birth_lambda = lambda;
        nc.size = H.size[c];
        clusters.push_back(nc);
        clusters[cl].children.push_back(id);
        clusters[cl].stability += H.size[c] * (lambda - clusters[cl].birth_lambda);
        work.push_back({c, id});
      }
    }
  }

  // 3. Selection. Children always have larger ids than their parent, so a reverse sweep is bottom-up.
  const std::size_t C = clusters.size();
  std::vector<char> selected(C, 0);
  const std::uint32_t max_size = P.max_cluster_size > 0 ? static_cast<std::uint32_t>(P.max_cluster_size)
                                                        : std::numeric_limits<std::uint32_t>::max();
  auto deselect_below = [&](std::int32_t c) {
    std::vector<std::int32_t> st(clusters[c].children.begin(), clusters[c].children.end());
    while (!st.empty()) {
      const auto v = st.back();
      st.pop_back();
      selected[v] = 0;
      st.insert(st.end(), clusters[v].children.begin(), clusters[v].children.end());
    }
  };
  const std::size_t first = P.allow_single_cluster ? 0 : 1;
  if (P.cluster_selection_method == "eom") {
    std::vector<double> stab(C);
    for (std::size_t c = 0; c < C; ++c) stab[c] = clusters[c].stability;
    for (std::size_t c = C; c-- > first;) {
      double subtree = 0;
      for (auto ch : clusters[c].children) subtree += stab[ch];
      if (subtree > stab[c] || clusters[c].size > max_size) {
        selected[c] = 0;
        stab[c] = subtree;
      } else {
        selected[c] = 1;
        deselect_below(static_cast<std::int32_t>(c));
      }
    }
  } else {
    for (std::size_t c = first; c < C; ++c) selected[c] = clusters[c].children.empty();
    if (C == 1 && P.allow_single_cluster) selected[0] = 1;
  }

  // 4. Epsilon (Malzer & Baum): a selected cluster born below epsilon is replaced by its first ancestor born at
  //    or above epsilon (never the root unless allow_single_cluster).
  if (P.cluster_selection_epsilon > 0) {
    const bool only_root = selected[0] && std::count(selected.begin(), selected.end(), 1) == 1;
    if (!only_root) {
      std::vector<char> result(C, 0), processed(C, 0);
      for (std::size_t c = 1; c < C; ++c) {
        if (!selected[c]) continue;
        const double birth_eps = 1.0 / clusters[c].birth_lambda;
        if (!(birth_eps < P.cluster_selection_epsilon)) {
          result[c] = 1;
          continue;
        }
        if (processed[c]) continue;
        std::int32_t v = static_cast<std::int32_t>(c);
        for (;;) {
          const std::int32_t parent = clusters[v].parent;
          if (parent == 0) {
            if (P.allow_single_cluster) v = 0;
            break;
          }
          v = parent;
          if (1.0 / clusters[v].birth_lambda > P.cluster_selection_epsilon) break;
        }
        result[v] = 1;
        std::vector<std::int32_t> st(clusters[v].children.begin(), clusters[v].children.end());
        while (!st.empty()) {
          const auto u = st.back();
          st.pop_back();
          processed[u] = 1;  // like the hdbscan library: descendants born above epsilon stay selected (nested)
          st.insert(st.end(), clusters[u].children.begin(), clusters[u].children.end());
        }
      }
      if (selected[0]) result[0] = 1;
      selected.swap(result);
    }
  }

  // 5. Labels: a point belongs to the nearest selected cluster at or above the one it fell out of.
  std::vector<std::int32_t> owner(C, -1);
  for (std::size_t c = 0; c < C; ++c) {
    if (selected[c]) owner[c] = static_cast<std::int32_t>(c);
    else if (clusters[c].parent >= 0) owner[c] = owner[clusters[c].parent];
  }
  std::vector<std::int64_t> first_point(C, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t o = owner[fell_from[i]];
    labels[i] = o;
    if (o >= 0 && first_point[o] < 0) first_point[o] = static_cast<std::int64_t>(i);
  }
  // Renumber by smallest member index, so ids do not depend on tree internals.
  std::vector<std::int32_t> order;
  for (std::size_t c = 0; c < C; ++c)
    if (first_point[c] >= 0) order.push_back(static_cast<std::int32_t>(c));
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return first_point[a] < first_point[b]; });
  std::vector<std::int32_t> rename(C, -1);
  for (std::size_t k = 0; k < order.size(); ++k) rename[order[k]] = static_cast<std::int32_t>(k);
  for (auto& l : labels)
    if (l >= 0) l = rename[l];

  // 6. Optionally keep the N largest clusters (SegContrast keeps 50), renumbering the kept ones in the same order.
  if (P.keep_largest > 0 && static_cast<int>(order.size()) > P.keep_largest) {
    std::vector<std::uint32_t> size(order.size(), 0);
    for (auto l : labels)
      if (l >= 0) ++size[l];
    std::vector<std::int32_t> ids(order.size());
    std::iota(ids.begin(), ids.end(), 0);
    std::stable_sort(ids.begin(), ids.end(), [&](auto a, auto b) { return size[a] > size[b]; });
    std::vector<char> keep(order.size(), 0);
    for (int k = 0; k < P.keep_largest; ++k) keep[ids[k]] = 1;
    std::vector<std::int32_t> kept_id(order.size(), -1);
    std::int32_t next = 0;
    for (std::size_t k = 0; k < order.size(); ++k)
      if (keep[k]) kept_id[k] = next++;
    for (auto& l : labels)
      if (l >= 0) l = kept_id[l];
  }
  return labels;
}

}  // namespace psa::preprocess
