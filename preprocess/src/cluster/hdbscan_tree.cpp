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

// The single-linkage hierarchy of a spanning tree sorted by weight: points are nodes 0..n-1; each run of equal
// weights creates one node per component it merges (so equal heights merge in one step).
Hierarchy build_hierarchy(const std::vector<MstEdge>& mst, std::size_t n, std::uint32_t& root) {
  Hierarchy tree(n);
  for (auto* v : {&tree.first_child, &tree.last_child, &tree.next_sibling}) v->reserve(2 * n);
  tree.distance.reserve(2 * n), tree.size.reserve(2 * n);
  UnionFind components(static_cast<std::uint32_t>(n));
  std::vector<std::uint32_t> node_of_root(n);  // the hierarchy node that a union-find root stands for
  std::iota(node_of_root.begin(), node_of_root.end(), 0u);
  std::vector<std::uint32_t> node_a, node_b, linked_at_level(2 * n, kNone);
  std::vector<std::int64_t> new_node_of_root(n, -1);
  std::vector<std::uint32_t> merged_roots;
  std::uint32_t level = 0;
  for (std::size_t begin = 0; begin < mst.size(); ++level) {
    std::size_t end = begin;
    while (end < mst.size() && mst[end].weight == mst[begin].weight) ++end;
    // The nodes each edge joins, as they stood before this level.
    node_a.clear(), node_b.clear();
    for (std::size_t e = begin; e < end; ++e) {
      if (mst[e].a >= n || mst[e].b >= n) throw Error("spanning tree edge refers to a point outside 0.." + std::to_string(n - 1));
      node_a.push_back(node_of_root[components.find(mst[e].a)]);
      node_b.push_back(node_of_root[components.find(mst[e].b)]);
    }
    for (std::size_t e = begin; e < end; ++e)
      if (!components.unite(mst[e].a, mst[e].b)) throw Error("the given edges contain a cycle: not a spanning tree");
    // One new node per merged component, parent of every node its edges joined.
    merged_roots.clear();
    for (std::size_t e = begin; e < end; ++e) {
      const std::uint32_t r = components.find(mst[e].a);
      if (new_node_of_root[r] < 0) {
        new_node_of_root[r] = tree.add(std::max(mst[begin].weight, kMinDistance));
        merged_roots.push_back(r);
      }
      const auto parent = static_cast<std::uint32_t>(new_node_of_root[r]);
      for (std::uint32_t child : {node_a[e - begin], node_b[e - begin]}) {
        if (linked_at_level[child] == level) continue;
        linked_at_level[child] = level;
        tree.add_child(parent, child);
      }
    }
    for (std::uint32_t r : merged_roots) {
      node_of_root[r] = static_cast<std::uint32_t>(new_node_of_root[r]);
      new_node_of_root[r] = -1;
    }
    begin = end;
  }
  root = node_of_root[components.find(0)];
  return tree;
}

struct CondensedTree {
  std::vector<Cluster> clusters;       // cluster 0 is the root; children have larger ids than their parent
  std::vector<std::int32_t> fell_from;  // per point: the cluster it fell out of
};

// The condensed tree, top-down. A split with >= 2 children of min_cluster_size points makes new clusters;
// smaller children's points fall out of the current cluster at that lambda.
CondensedTree condense(const Hierarchy& tree, std::uint32_t root, std::size_t n, std::uint32_t min_cluster_size) {
  CondensedTree out;
  out.clusters.resize(1);
  out.clusters[0].size = tree.size[root];
  out.fell_from.assign(n, 0);
  auto& clusters = out.clusters;
  std::vector<std::uint32_t> below;
  auto fall_out = [&](std::uint32_t node, std::int32_t cluster, double lambda) {
    below.assign(1, node);
    while (!below.empty()) {
      const std::uint32_t v = below.back();
      below.pop_back();
      if (tree.is_point(v)) {
        out.fell_from[v] = cluster;
        clusters[cluster].stability += lambda - clusters[cluster].birth_lambda;
      } else {
        for (std::uint32_t c = tree.first_child[v]; c != kNone; c = tree.next_sibling[c]) below.push_back(c);
      }
    }
  };
  std::vector<std::pair<std::uint32_t, std::int32_t>> work{{root, 0}};  // (hierarchy node, cluster it continues)
  while (!work.empty()) {
    auto [node, cluster] = work.back();
    work.pop_back();
    if (tree.is_point(node)) {  // a lone point reached as the continuation of a cluster (min_cluster_size 1)
      fall_out(node, cluster, clusters[cluster].birth_lambda);
      continue;
    }
    const double lambda = 1.0 / tree.distance[node];
    std::uint32_t big_children = 0;
    for (std::uint32_t c = tree.first_child[node]; c != kNone; c = tree.next_sibling[c]) big_children += tree.size[c] >= min_cluster_size;
    for (std::uint32_t c = tree.first_child[node]; c != kNone; c = tree.next_sibling[c]) {
      if (tree.size[c] < min_cluster_size) {
        fall_out(c, cluster, lambda);
      } else if (big_children == 1) {
        work.push_back({c, cluster});
      } else {
        const auto id = static_cast<std::int32_t>(clusters.size());
        Cluster born;
        born.parent = cluster;
        born.birth_lambda = lambda;
        born.size = tree.size[c];
        clusters.push_back(born);
        clusters[cluster].children.push_back(id);
        clusters[cluster].stability += tree.size[c] * (lambda - clusters[cluster].birth_lambda);
        work.push_back({c, id});
      }
    }
  }
  return out;
}

// Every descendant of `cluster`, depth first.
template <class Visit>
void for_each_descendant(const std::vector<Cluster>& clusters, std::int32_t cluster, Visit&& visit) {
  std::vector<std::int32_t> stack(clusters[cluster].children.begin(), clusters[cluster].children.end());
  while (!stack.empty()) {
    const auto v = stack.back();
    stack.pop_back();
    visit(v);
    stack.insert(stack.end(), clusters[v].children.begin(), clusters[v].children.end());
  }
}

// Excess of mass ("eom") or leaf selection. Children have larger ids than their parent, so a reverse sweep is
// bottom-up.
std::vector<char> select_clusters(const std::vector<Cluster>& clusters, const HdbscanParams& params) {
  const std::size_t count = clusters.size();
  std::vector<char> selected(count, 0);
  const std::uint32_t max_size = params.max_cluster_size > 0 ? static_cast<std::uint32_t>(params.max_cluster_size)
                                                             : std::numeric_limits<std::uint32_t>::max();
  const std::size_t first = params.allow_single_cluster ? 0 : 1;
  if (params.cluster_selection_method == "eom") {
    std::vector<double> stability(count);
    for (std::size_t c = 0; c < count; ++c) stability[c] = clusters[c].stability;
    for (std::size_t c = count; c-- > first;) {
      double subtree = 0;
      for (auto child : clusters[c].children) subtree += stability[child];
      if (subtree > stability[c] || clusters[c].size > max_size) {
        selected[c] = 0;
        stability[c] = subtree;
      } else {
        selected[c] = 1;
        for_each_descendant(clusters, static_cast<std::int32_t>(c), [&](std::int32_t v) { selected[v] = 0; });
      }
    }
  } else {
    for (std::size_t c = first; c < count; ++c) selected[c] = clusters[c].children.empty();
    if (count == 1 && params.allow_single_cluster) selected[0] = 1;
  }
  return selected;
}

// Epsilon (Malzer & Baum): a selected cluster born below epsilon is replaced by its first ancestor born at or
// above epsilon (never the root unless allow_single_cluster).
void apply_selection_epsilon(const std::vector<Cluster>& clusters, const HdbscanParams& params, std::vector<char>& selected) {
  const std::size_t count = clusters.size();
  const bool only_root = selected[0] && std::count(selected.begin(), selected.end(), 1) == 1;
  if (only_root) return;
  std::vector<char> result(count, 0), processed(count, 0);
  for (std::size_t c = 1; c < count; ++c) {
    if (!selected[c]) continue;
    const double birth_epsilon = 1.0 / clusters[c].birth_lambda;
    if (!(birth_epsilon < params.cluster_selection_epsilon)) {
      result[c] = 1;
      continue;
    }
    if (processed[c]) continue;
    std::int32_t v = static_cast<std::int32_t>(c);
    for (;;) {
      const std::int32_t parent = clusters[v].parent;
      if (parent == 0) {
        if (params.allow_single_cluster) v = 0;
        break;
      }
      v = parent;
      if (1.0 / clusters[v].birth_lambda > params.cluster_selection_epsilon) break;
    }
    result[v] = 1;
    // Like the hdbscan library: descendants born above epsilon stay selected (nested).
    for_each_descendant(clusters, v, [&](std::int32_t u) { processed[u] = 1; });
  }
  if (selected[0]) result[0] = 1;
  selected.swap(result);
}

// A point belongs to the nearest selected cluster at or above the one it fell out of; clusters are numbered by
// their smallest member index, so ids do not depend on tree internals. Returns the labels and the cluster count.
std::vector<std::int32_t> label_points(const CondensedTree& condensed, const std::vector<char>& selected, std::size_t& clusters_found) {
  const auto& clusters = condensed.clusters;
  const std::size_t count = clusters.size();
  std::vector<std::int32_t> owner(count, -1);
  for (std::size_t c = 0; c < count; ++c) {
    if (selected[c]) owner[c] = static_cast<std::int32_t>(c);
    else if (clusters[c].parent >= 0) owner[c] = owner[clusters[c].parent];
  }
  const std::size_t n = condensed.fell_from.size();
  std::vector<std::int32_t> labels(n, -1);
  std::vector<std::int64_t> first_point(count, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t o = owner[condensed.fell_from[i]];
    labels[i] = o;
    if (o >= 0 && first_point[o] < 0) first_point[o] = static_cast<std::int64_t>(i);
  }
  std::vector<std::int32_t> order;
  for (std::size_t c = 0; c < count; ++c)
    if (first_point[c] >= 0) order.push_back(static_cast<std::int32_t>(c));
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return first_point[a] < first_point[b]; });
  std::vector<std::int32_t> rename(count, -1);
  for (std::size_t k = 0; k < order.size(); ++k) rename[order[k]] = static_cast<std::int32_t>(k);
  for (auto& l : labels)
    if (l >= 0) l = rename[l];
  clusters_found = order.size();
  return labels;
}

// Keeps the `keep` largest of `clusters_found` clusters (SegContrast keeps 50), renumbering the kept ones in the
// same order; the others become noise.
void keep_largest_clusters(std::vector<std::int32_t>& labels, std::size_t clusters_found, int keep) {
  if (keep <= 0 || static_cast<int>(clusters_found) <= keep) return;
  std::vector<std::uint32_t> size(clusters_found, 0);
  for (auto l : labels)
    if (l >= 0) ++size[l];
  std::vector<std::int32_t> by_size(clusters_found);
  std::iota(by_size.begin(), by_size.end(), 0);
  std::stable_sort(by_size.begin(), by_size.end(), [&](auto a, auto b) { return size[a] > size[b]; });
  std::vector<char> kept(clusters_found, 0);
  for (int k = 0; k < keep; ++k) kept[by_size[k]] = 1;
  std::vector<std::int32_t> kept_id(clusters_found, -1);
  std::int32_t next = 0;
  for (std::size_t k = 0; k < clusters_found; ++k)
    if (kept[k]) kept_id[k] = next++;
  for (auto& l : labels)
    if (l >= 0) l = kept_id[l];
}

}  // namespace

std::vector<std::int32_t> labels_from_mst(std::vector<MstEdge> mst, std::size_t n, const HdbscanParams& params) {
  params.validate();
  if (n < 2) return std::vector<std::int32_t>(n, -1);
  if (mst.size() != n - 1)
    throw Error("spanning tree has " + std::to_string(mst.size()) + " edges, expected " + std::to_string(n - 1));
  const auto by_weight = [](const MstEdge& a, const MstEdge& b) { return a.weight < b.weight; };
  if (!std::is_sorted(mst.begin(), mst.end(), by_weight)) std::sort(mst.begin(), mst.end(), by_weight);

  std::uint32_t root = 0;
  const Hierarchy hierarchy = build_hierarchy(mst, n, root);
  const CondensedTree condensed = condense(hierarchy, root, n, static_cast<std::uint32_t>(params.min_cluster_size));
  std::vector<char> selected = select_clusters(condensed.clusters, params);
  if (params.cluster_selection_epsilon > 0) apply_selection_epsilon(condensed.clusters, params, selected);
  std::size_t clusters_found = 0;
  std::vector<std::int32_t> labels = label_points(condensed, selected, clusters_found);
  keep_largest_clusters(labels, clusters_found, params.keep_largest);
  return labels;
}

}  // namespace psa::preprocess
