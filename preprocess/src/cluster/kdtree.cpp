#include "psa/preprocess/cluster/kdtree.hpp"

#include <algorithm>
#include <limits>
#include <numeric>
#include <type_traits>

namespace psa::preprocess {

KdTree3::KdTree3(const float* xyz, std::uint32_t n, std::uint32_t leaf_size) {
  // Build over an index permutation (input order coordinates stay put), then lay the coordinates out in tree
  // order once: no per-level copies of the coordinate arrays.
  x_.resize(n), y_.resize(n), z_.resize(n), index_.resize(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    x_[i] = xyz[3 * i], y_[i] = xyz[3 * i + 1], z_[i] = xyz[3 * i + 2];
    index_[i] = i;
  }
  nodes_.reserve(2 * (n / std::max<std::uint32_t>(leaf_size, 1) + 1));
  if (n > 0) build(0, n, std::max<std::uint32_t>(leaf_size, 1));
  std::vector<float> t(n);
  for (auto* v : {&x_, &y_, &z_}) {
    for (std::uint32_t k = 0; k < n; ++k) t[k] = (*v)[index_[k]];
    v->swap(t);
  }
}

std::int32_t KdTree3::build(std::uint32_t begin, std::uint32_t end, std::uint32_t leaf_size) {
  // During the build x_, y_, z_ are in input order and index_[begin, end) lists the node's points.
  const auto id = static_cast<std::int32_t>(nodes_.size());
  nodes_.push_back({});
  Node nd;
  nd.begin = begin, nd.end = end;
  nd.lo[0] = nd.lo[1] = nd.lo[2] = std::numeric_limits<float>::max();
  nd.hi[0] = nd.hi[1] = nd.hi[2] = std::numeric_limits<float>::lowest();
  for (std::uint32_t k = begin; k < end; ++k) {
    const std::uint32_t i = index_[k];
    nd.lo[0] = std::min(nd.lo[0], x_[i]), nd.hi[0] = std::max(nd.hi[0], x_[i]);
    nd.lo[1] = std::min(nd.lo[1], y_[i]), nd.hi[1] = std::max(nd.hi[1], y_[i]);
    nd.lo[2] = std::min(nd.lo[2], z_[i]), nd.hi[2] = std::max(nd.hi[2], z_[i]);
  }
  if (end - begin > leaf_size) {
    // Split the widest dimension at the median; nth_element keeps this O(n log n) overall.
    const float ext[3] = {nd.hi[0] - nd.lo[0], nd.hi[1] - nd.lo[1], nd.hi[2] - nd.lo[2]};
    const int dim = ext[0] >= ext[1] ? (ext[0] >= ext[2] ? 0 : 2) : (ext[1] >= ext[2] ? 1 : 2);
    if (ext[dim] > 0) {
      const std::vector<float>& key = dim == 0 ? x_ : (dim == 1 ? y_ : z_);
      const std::uint32_t mid = (end - begin) / 2;
      std::nth_element(index_.begin() + begin, index_.begin() + begin + mid, index_.begin() + end,
                       [&](std::uint32_t a, std::uint32_t b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
      nd.left = build(begin, begin + mid, leaf_size);
      nd.right = build(begin + mid, end, leaf_size);
      nodes_[nd.left].parent = id;
      nodes_[nd.right].parent = id;
    }
    // All points identical along every axis (ext == 0): keep one big leaf; nothing can separate them.
  }
  nd.parent = nodes_[id].parent;
  nodes_[id] = nd;
  return id;
}

void KdTree3::all_knn(int k, std::vector<double>& dist2, std::vector<std::uint32_t>& ids) const {
  const std::uint32_t n = size();
  const auto K = static_cast<std::uint32_t>(std::max(k, 1));
  dist2.assign(std::size_t{n} * K, std::numeric_limits<double>::infinity());
  ids.assign(std::size_t{n} * K, std::numeric_limits<std::uint32_t>::max());
  if (n == 0) return;
  // Queries are answered a leaf at a time: the tree is walked once per query leaf with the leaf's box and the
  // largest current k-th distance of its points, which amortises the traversal over the leaf's points.
  // Each query keeps its K best in a max-heap stored directly in the output arrays: the root (slot 0) is the
  // k-th distance, which is all HDBSCAN needs from the order.
  std::vector<std::int32_t> stack;
  std::vector<double> d2buf;
  std::vector<std::uint32_t> fill;  // heap size per query of the current leaf
  stack.reserve(128);
  auto push = [K](double* hd, std::uint32_t* hi, std::uint32_t& size, double d, std::uint32_t id) {
    std::uint32_t pos;
    if (size < K) {
      pos = size++;
      while (pos > 0) {  // sift up
        const std::uint32_t parent = (pos - 1) / 2;
        if (hd[parent] >= d) break;
        hd[pos] = hd[parent], hi[pos] = hi[parent];
        pos = parent;
      }
    } else {
      if (!(d < hd[0])) return;
      pos = 0;
      for (;;) {  // sift down from the root, replacing it
        std::uint32_t c = 2 * pos + 1;
        if (c >= K) break;
        if (c + 1 < K && hd[c + 1] > hd[c]) ++c;
        if (hd[c] <= d) break;
        hd[pos] = hd[c], hi[pos] = hi[c];
        pos = c;
      }
    }
    hd[pos] = d, hi[pos] = id;
  };
  for (std::size_t li = 0; li < nodes_.size(); ++li) {
    const Node& L = nodes_[li];
    if (!L.leaf()) continue;
    const std::uint32_t nq = L.end - L.begin;
    fill.assign(nq, 0);
    auto thr = [&](std::uint32_t a) {
      return fill[a] < K ? std::numeric_limits<double>::infinity() : dist2[std::size_t{L.begin + a} * K];
    };
    auto scan = [&](const Node& M) {
      const std::uint32_t m = M.end - M.begin;
      d2buf.resize(m);
      for (std::uint32_t a = 0; a < nq; ++a) {
        const std::uint32_t p = L.begin + a;
        const double px = x_[p], py = y_[p], pz = z_[p];
        if (box_dist2(M, px, py, pz) > thr(a)) continue;
        for (std::uint32_t j = 0; j < m; ++j)  // vectorisable distance pass
          d2buf[j] = squared_distance(px, py, pz, x_[M.begin + j], y_[M.begin + j], z_[M.begin + j]);
        double* hd = &dist2[std::size_t{p} * K];
        std::uint32_t* hi = &ids[std::size_t{p} * K];
        for (std::uint32_t j = 0; j < m; ++j) push(hd, hi, fill[a], d2buf[j], M.begin + j);
      }
    };
    auto bound = [&] {
      double r = 0;
      for (std::uint32_t a = 0; a < nq; ++a) r = std::max(r, thr(a));
      return r;
    };
    // Start at the query leaf and climb: at each ancestor, search the sibling subtree; stop as soon as every
    // query's k-th distance is within the ancestor's box (nothing outside can be nearer).
    scan(L);
    double R = bound();
    std::int32_t from = static_cast<std::int32_t>(li);
    for (std::int32_t up = L.parent; up >= 0; from = up, up = nodes_[up].parent) {
      const Node& A = nodes_[from];
      bool enclosed = true;
      for (std::uint32_t a = 0; a < nq && enclosed; ++a) {
        const std::uint32_t p = L.begin + a;
        const double in = KdTree3::inner_dist(A, x_[p], y_[p], z_[p]);
        enclosed = in * in >= thr(a);
      }
      if (enclosed) break;
      const std::int32_t sibling = nodes_[up].left == from ? nodes_[up].right : nodes_[up].left;
      stack.clear();
      stack.push_back(sibling);
      while (!stack.empty()) {
        const std::int32_t id = stack.back();
        stack.pop_back();
        const Node& nd = nodes_[id];
        if (KdTree3::box_box_dist2(nd, L) > R) continue;
        if (nd.leaf()) {
          scan(nd);
          R = bound();
          continue;
        }
        const double dl = KdTree3::box_box_dist2(nodes_[nd.left], L), dr = KdTree3::box_box_dist2(nodes_[nd.right], L);
        push_children_nearer_first(stack, nd, dl, dr);
      }
    }
  }
}

}  // namespace psa::preprocess
