#include "psa/preprocess/cluster/kdtree.hpp"

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>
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
  // Leaves in node-id order cover tree slots 0..n-1 left to right, so each leaf's results are appended: no
  // fill of the whole output first (13 MB for 52k points and k = 21).
  dist2.clear(), ids.clear();
  dist2.reserve(std::size_t{n} * K), ids.reserve(std::size_t{n} * K);
  if (n == 0) return;
  // Queries are answered a leaf at a time: the tree is walked once per query leaf with the leaf's box and the
  // largest current k-th distance of its points, which amortises the traversal over the leaf's points.
  // Each query keeps its K best in a max-heap (in a per-leaf buffer, appended to the output when the leaf is
  // done): the root (slot 0) is the k-th distance, which is all HDBSCAN needs from the order.
  NodeStack stack;
  std::vector<float> d2f;             // float squared distances from one query to one leaf
  std::vector<std::uint32_t> pass;   // leaf slots that survive the float prefilter
  // Outside this range of squared distances (m^2) the float prefilter is skipped: above, floats could overflow
  // (this also covers the not-yet-full heap, inf); below, float underflow would no longer be negligible
  // against the margin (this covers duplicates, t = 0).
  constexpr double kFloatFilterMin = 1e-30, kFloatFilterMax = 1e30;
  std::vector<std::uint32_t> fill;  // heap size per query of the current leaf
  std::vector<double> heap_d;       // the current leaf's heaps (squared distances), K + 1 slots per query
  std::vector<std::uint32_t> heap_i;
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
        c += hd[c + 1] > hd[c];  // slot K is a -inf sentinel, so no bounds test and no branch here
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
    if (dist2.size() != std::size_t{L.begin} * K) throw std::logic_error("KD-tree leaves are not in slot order");
    fill.assign(nq, 0);
    // The leaf's heaps live in a local buffer of K + 1 slots per query, the last one a -inf sentinel.
    heap_d.assign(std::size_t{nq} * (K + 1), std::numeric_limits<double>::infinity());
    heap_i.assign(std::size_t{nq} * (K + 1), std::numeric_limits<std::uint32_t>::max());
    for (std::uint32_t a = 0; a < nq; ++a) heap_d[std::size_t{a} * (K + 1) + K] = -std::numeric_limits<double>::infinity();
    auto thr = [&](std::uint32_t a) {
      return fill[a] < K ? std::numeric_limits<double>::infinity() : heap_d[std::size_t{a} * (K + 1)];
    };
    auto scan = [&](const Node& M) {
      const std::uint32_t m = M.end - M.begin;
      const float *mx = &x_[M.begin], *my = &y_[M.begin], *mz = &z_[M.begin];
      d2f.resize(m), pass.resize(m);
      for (std::uint32_t a = 0; a < nq; ++a) {
        const std::uint32_t p = L.begin + a;
        const double px = x_[p], py = y_[p], pz = z_[p];
        const double t = thr(a);
        if (box_dist2(M, px, py, pz) > t) continue;
        double* hd = &heap_d[std::size_t{a} * (K + 1)];
        std::uint32_t* hi = &heap_i[std::size_t{a} * (K + 1)];
        if (!(t < kFloatFilterMax) || t < kFloatFilterMin) {  // heap not full yet, duplicates, absurd coordinates
          for (std::uint32_t j = 0; j < m; ++j)
            push(hd, hi, fill[a], squared_distance(px, py, pz, mx[j], my[j], mz[j]), M.begin + j);
          continue;
        }
        // Float prefilter: a float squared distance is within a relative ~3e-7 of the exact one (five roundings
        // of 2^-24, plus at most ~1e-44 absolute from underflow), so a point it puts beyond t (1 + 4e-6) is
        // certainly not nearer than t. Only the survivors get the exact double distance, so core distances stay
        // bit-identical to the double computation.
        const float fx = x_[p], fy = y_[p], fz = z_[p];
        const auto tf = static_cast<float>(t * (1 + 4e-6));
        for (std::uint32_t j = 0; j < m; ++j) {  // vectorisable
          const float dx = fx - mx[j], dy = fy - my[j], dz = fz - mz[j];
          d2f[j] = dx * dx + dy * dy + dz * dz;
        }
        std::uint32_t survivors = 0;
        for (std::uint32_t j = 0; j < m; ++j) {  // branch-free compaction
          pass[survivors] = j;
          survivors += d2f[j] <= tf;
        }
        for (std::uint32_t s = 0; s < survivors; ++s) {
          const std::uint32_t j = pass[s];
          push(hd, hi, fill[a], squared_distance(px, py, pz, mx[j], my[j], mz[j]), M.begin + j);
        }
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
    for (std::uint32_t a = 0; a < nq; ++a) {
      const double* hd = &heap_d[std::size_t{a} * (K + 1)];
      const std::uint32_t* hi = &heap_i[std::size_t{a} * (K + 1)];
      dist2.insert(dist2.end(), hd, hd + K);
      ids.insert(ids.end(), hi, hi + K);
    }
  }
}

}  // namespace psa::preprocess
