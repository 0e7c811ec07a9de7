#include "psa/preprocess/cluster/kdtree.hpp"

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <limits>
#include <memory>

#include "kdtree_walk.hpp"
#include "psa/common/error.hpp"
#include "simd_platform.hpp"

namespace psa::preprocess {

// A point during the build: its coordinates next to its input index, so that the bounding boxes are computed
// over contiguous memory.
struct KdTree3::BuildPoint {
  float c[3];
  std::uint32_t index;
};

struct KdTree3::Box {
  float lo[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                 std::numeric_limits<float>::max()};
  float hi[3] = {std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest(),
                 std::numeric_limits<float>::lowest()};
  void add(const float* c) {
    for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], c[d]), hi[d] = std::max(hi[d], c[d]);
  }
};

namespace {

// The build's sort key along one axis: the coordinate's bits mapped to an unsigned integer that orders like
// the float, above the input index. Keys are distinct, and equal coordinates order by input index.
std::uint64_t split_key(float v, std::uint32_t index) {
  v += 0.0f;  // -0 -> +0, so that the two zeros compare equal as floats do
  std::uint32_t b;
  std::memcpy(&b, &v, sizeof b);
  b = (b & 0x80000000u) ? ~b : (b | 0x80000000u);
  return (std::uint64_t{b} << 32) | index;
}

// Moves the k-th smallest of a[0, n) (distinct keys) to a[k], smaller ones before it and larger ones after.
// Quickselect with a median-of-three pivot and a branch-free partition into `tmp` (each key is written to both
// ends; the wrong copy is overwritten later), so that no load waits on the store before it. std::nth_element's
// partition branches on every comparison, which mispredicts half the time on coordinates. After too many rounds
// (a bad pivot sequence) it hands over to std::nth_element, so it stays O(n log n).
void select_kth(std::uint64_t* a, std::uint64_t* tmp, std::size_t n, std::size_t k) {
  std::size_t lo = 0, hi = n;
  for (int rounds = 0; hi - lo > 24; ++rounds) {
    if (rounds > 64) {
      std::nth_element(a + lo, a + k, a + hi);
      return;
    }
    const std::uint64_t x = a[lo], y = a[lo + (hi - lo) / 2], z = a[hi - 1];
    const std::uint64_t pivot = std::max(std::min(x, y), std::min(std::max(x, y), z));
    std::size_t l = lo, r = hi - 1;
    for (std::size_t i = lo; i < hi; ++i) {
      const std::uint64_t v = a[i];
      const bool below = v < pivot;
      tmp[l] = v;
      tmp[r] = v;
      l += below;
      r -= !below;
    }
    std::memcpy(a + lo, tmp + lo, (hi - lo) * sizeof *a);
    // [lo, l) < pivot <= [l, hi). The pivot is the median of three distinct keys, so both sides are non-empty.
    if (k < l) {
      hi = l;
    } else {
      lo = l;
    }
  }
  std::sort(a + lo, a + hi);
}

}  // namespace

KdTree3::KdTree3(const float* xyz, std::uint32_t n, std::uint32_t leaf_size) {
  std::vector<BuildPoint> pts(n);
  Box box;
  for (std::uint32_t i = 0; i < n; ++i) {
    pts[i] = {{xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]}, i};
    box.add(pts[i].c);
  }
  nodes_.reserve(2 * (n / std::max<std::uint32_t>(leaf_size, 1) + 1));
  std::vector<std::uint64_t> keys(n), tmp(n);  // split keys and the selection's scratch
  if (n > 0) build(pts.data(), keys.data(), tmp.data(), xyz, 0, n, std::max<std::uint32_t>(leaf_size, 1), box);
  // Tree order, as structure of arrays.
  x_.resize(n), y_.resize(n), z_.resize(n), index_.resize(n);
  for (std::uint32_t k = 0; k < n; ++k) x_[k] = pts[k].c[0], y_[k] = pts[k].c[1], z_[k] = pts[k].c[2], index_[k] = pts[k].index;
}

std::int32_t KdTree3::build(BuildPoint* pts, std::uint64_t* keys, std::uint64_t* tmp, const float* xyz,
                            std::uint32_t begin, std::uint32_t end, std::uint32_t leaf_size, const Box& box) {
  // `box` is the bounding box of pts[begin, end), computed by the caller while it placed them.
  const auto id = static_cast<std::int32_t>(nodes_.size());
  nodes_.push_back({});
  Node nd;
  nd.begin = begin, nd.end = end;
  for (int d = 0; d < 3; ++d) nd.lo[d] = box.lo[d], nd.hi[d] = box.hi[d];
  if (end - begin > leaf_size) {
    // Split the widest dimension at the median (by coordinate, then input index); selection keeps this
    // O(n log n) overall, and the split does not depend on the standard library.
    const float ext[3] = {nd.hi[0] - nd.lo[0], nd.hi[1] - nd.lo[1], nd.hi[2] - nd.lo[2]};
    const int dim = ext[0] >= ext[1] ? (ext[0] >= ext[2] ? 0 : 2) : (ext[1] >= ext[2] ? 1 : 2);
    if (ext[dim] > 0) {
      // The median rounded down to a multiple of the leaf size (at least one leaf): leaves come out full, which
      // is what the SIMD kNN kernel wants (16 queries per leaf fill its 16 lanes; plain medians give ~13).
      const std::uint32_t count = end - begin;
      const std::uint32_t mid = std::max(leaf_size, count / 2 / leaf_size * leaf_size);
      for (std::uint32_t k = begin; k < end; ++k) keys[k] = split_key(pts[k].c[dim], pts[k].index);
      select_kth(keys + begin, tmp + begin, end - begin, mid);
      // Place the points in their new order and take the two children's boxes on the way.
      auto place = [&](std::uint32_t from, std::uint32_t to) {
        Box b;
        for (std::uint32_t k = from; k < to; ++k) {
          const auto i = static_cast<std::uint32_t>(keys[k]);
          pts[k] = {{xyz[3 * std::size_t{i}], xyz[3 * std::size_t{i} + 1], xyz[3 * std::size_t{i} + 2]}, i};
          b.add(pts[k].c);
        }
        return b;
      };
      const Box lbox = place(begin, begin + mid), rbox = place(begin + mid, end);
      nd.left = build(pts, keys, tmp, xyz, begin, begin + mid, leaf_size, lbox);
      nd.right = build(pts, keys, tmp, xyz, begin + mid, end, leaf_size, rbox);
      nodes_[nd.left].parent = id;
      nodes_[nd.right].parent = id;
    }
    // All points identical along every axis (ext == 0): keep one big leaf; nothing can separate them.
  }
  nd.parent = nodes_[id].parent;
  nodes_[id] = nd;
  return id;
}

namespace {

// Where all_knn's results go: per tree slot q, ids[q * K .. q * K + K) and either all K squared distances
// (all_d2, same layout) or only the k-th (kth_d2[q]); the other pointer is null.
struct KnnOutput {
  double* all_d2 = nullptr;
  double* kth_d2 = nullptr;
  std::uint32_t* ids = nullptr;
  std::uint32_t K = 0;
  // Stores query q's K results, given in max-heap order (slot 0 the k-th distance).
  void store(std::uint32_t q, const double* d2, const std::uint32_t* id) const {
    const std::size_t o = std::size_t{q} * K;
    for (std::uint32_t r = 0; r < K; ++r) ids[o + r] = id[r];
    if (all_d2)
      for (std::uint32_t r = 0; r < K; ++r) all_d2[o + r] = d2[r];
    if (kth_d2) kth_d2[q] = d2[0];
  }
};

// Buffers reused across leaves, so that the search allocates nothing per leaf.
struct KnnScratch {
  NodeStack stack;
  std::vector<float> d2f;             // float squared distances from one query to one leaf
  std::vector<std::uint32_t> pass;    // leaf slots that survive the float prefilter
  std::vector<std::uint32_t> fill;    // heap size per query of the current block
  std::vector<double> heap_d;         // the current block's heaps (squared distances), K + 1 slots per query
  std::vector<std::uint32_t> heap_i;
  std::vector<double> out_d;          // one block's results, K per query, before they are appended
  std::vector<std::uint32_t> out_i;
};

// Pushes (d, id) into a max-heap of at most K entries (slot 0 the largest) if it is nearer than the root.
// The heap has K + 1 slots, the last a -inf sentinel, so the sift-down needs no bounds test.
inline void heap_push(double* hd, std::uint32_t* hi, std::uint32_t& size, std::uint32_t K, double d,
                      std::uint32_t id) {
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
      std::uint32_t child = 2 * pos + 1;
      if (child >= K) break;
      child += hd[child + 1] > hd[child];  // slot K is the sentinel: no branch here
      if (hd[child] <= d) break;
      hd[pos] = hd[child], hi[pos] = hi[child];
      pos = child;
    }
  }
  hd[pos] = d, hi[pos] = id;
}

// The portable search of one block of queries that share a leaf. The block is searched together: the tree is
// walked once with the leaf's box and the largest current k-th distance of its queries, which amortises the
// traversal over them. Each query keeps its K best in a max-heap: the root (slot 0) is the k-th distance,
// which is all HDBSCAN needs from the order.
class PortableKnnBlock {
 public:
  PortableKnnBlock(const KdTree3& tree, std::size_t leaf, std::uint32_t first, std::uint32_t count, std::uint32_t K,
                   KnnScratch& scratch)
      : nodes_(tree.nodes()), x_(tree.x().data()), y_(tree.y().data()), z_(tree.z().data()), leaf_(leaf),
        first_(first), count_(count), K_(K), sc_(scratch) {
    sc_.fill.assign(count_, 0);
    sc_.heap_d.assign(std::size_t{count_} * (K_ + 1), std::numeric_limits<double>::infinity());
    sc_.heap_i.assign(std::size_t{count_} * (K_ + 1), std::numeric_limits<std::uint32_t>::max());
    for (std::uint32_t a = 0; a < count_; ++a) heap_d(a)[K_] = -std::numeric_limits<double>::infinity();
  }

  // Start at the query leaf and climb: at each ancestor, search the sibling subtree; stop as soon as every
  // query's k-th distance is within the ancestor's box (nothing outside can be nearer).
  void search() {
    const KdTree3::Node& query_leaf = nodes_[leaf_];
    scan_leaf(query_leaf);
    double bound = block_bound();
    auto from = static_cast<std::int32_t>(leaf_);
    for (std::int32_t up = query_leaf.parent; up >= 0; from = up, up = nodes_[up].parent) {
      if (all_enclosed_by(nodes_[from])) break;
      const std::int32_t sibling = nodes_[up].left == from ? nodes_[up].right : nodes_[up].left;
      sc_.stack.clear();
      sc_.stack.push_back(sibling);
      while (!sc_.stack.empty()) {
        const KdTree3::Node& nd = nodes_[sc_.stack.top_node()];
        sc_.stack.pop_back();
        if (box_box_dist2(nd, query_leaf) > bound) continue;
        if (nd.leaf()) {
          scan_leaf(nd);
          bound = block_bound();
          continue;
        }
        push_children_nearer_first(sc_.stack, nd, box_box_dist2(nodes_[nd.left], query_leaf),
                                   box_box_dist2(nodes_[nd.right], query_leaf));
      }
    }
  }

  // K results per query, max-heap order.
  void write(double* out_d, std::uint32_t* out_i) const {
    for (std::uint32_t a = 0; a < count_; ++a) {
      const double* hd = &sc_.heap_d[std::size_t{a} * (K_ + 1)];
      const std::uint32_t* hi = &sc_.heap_i[std::size_t{a} * (K_ + 1)];
      std::copy(hd, hd + K_, out_d + std::size_t{a} * K_);
      std::copy(hi, hi + K_, out_i + std::size_t{a} * K_);
    }
  }

 private:
  // Outside this range of squared distances (m^2) the float prefilter is skipped: above, floats could overflow
  // (this also covers the not-yet-full heap, inf); below, float underflow would no longer be negligible
  // against the margin (this covers duplicates, t = 0).
  static constexpr double kFloatFilterMin = 1e-30, kFloatFilterMax = 1e30;

  double* heap_d(std::uint32_t a) { return &sc_.heap_d[std::size_t{a} * (K_ + 1)]; }
  std::uint32_t* heap_i(std::uint32_t a) { return &sc_.heap_i[std::size_t{a} * (K_ + 1)]; }
  // Query a's current k-th squared distance (inf until its heap is full).
  double kth(std::uint32_t a) const {
    return sc_.fill[a] < K_ ? std::numeric_limits<double>::infinity() : sc_.heap_d[std::size_t{a} * (K_ + 1)];
  }
  double block_bound() const {
    double bound = 0;
    for (std::uint32_t a = 0; a < count_; ++a) bound = std::max(bound, kth(a));
    return bound;
  }
  bool all_enclosed_by(const KdTree3::Node& ancestor) const {
    for (std::uint32_t a = 0; a < count_; ++a) {
      const std::uint32_t p = first_ + a;
      const double inner = inner_dist(ancestor, x_[p], y_[p], z_[p]);
      if (!(inner * inner >= kth(a))) return false;
    }
    return true;
  }

  void scan_leaf(const KdTree3::Node& leaf) {
    for (std::uint32_t a = 0; a < count_; ++a) {
      const std::uint32_t p = first_ + a;
      const double kth_a = kth(a);
      // A full heap of exact duplicates (k-th distance 0) cannot improve; without this test a big leaf of
      // identical points (a leaf that cannot be split) costs its size squared.
      if (kth_a == 0 || box_dist2(leaf, x_[p], y_[p], z_[p]) > kth_a) continue;
      if (!(kth_a < kFloatFilterMax) || kth_a < kFloatFilterMin)  // heap not full yet, duplicates, absurd coordinates
        scan_exact(a, leaf);
      else
        scan_prefiltered(a, leaf, kth_a);
    }
  }

  void scan_exact(std::uint32_t a, const KdTree3::Node& leaf) {
    const std::uint32_t p = first_ + a;
    const double px = x_[p], py = y_[p], pz = z_[p];
    double* hd = heap_d(a);
    std::uint32_t* hi = heap_i(a);
    std::uint32_t& fill = sc_.fill[a];
    for (std::uint32_t slot = leaf.begin; slot < leaf.end && !(fill == K_ && hd[0] == 0); ++slot)
      heap_push(hd, hi, fill, K_, squared_distance(px, py, pz, x_[slot], y_[slot], z_[slot]), slot);
  }

  // Float prefilter: a float squared distance is within a relative ~3e-7 of the exact one (five roundings of
  // 2^-24, plus at most ~1e-44 absolute from underflow), so a point it puts beyond t (1 + 4e-6) is certainly not
  // nearer than t. Only the survivors get the exact double distance, so core distances stay bit-identical to the
  // double computation.
  void scan_prefiltered(std::uint32_t a, const KdTree3::Node& leaf, double kth_a) {
    const std::uint32_t size = leaf.end - leaf.begin;
    const float *lx = x_ + leaf.begin, *ly = y_ + leaf.begin, *lz = z_ + leaf.begin;
    sc_.d2f.resize(size), sc_.pass.resize(size);
    float* d2f = sc_.d2f.data();
    std::uint32_t* pass = sc_.pass.data();
    const std::uint32_t p = first_ + a;
    const float fx = x_[p], fy = y_[p], fz = z_[p];
    const auto threshold = static_cast<float>(kth_a * (1 + 4e-6));
    for (std::uint32_t j = 0; j < size; ++j) {  // vectorisable
      const float dx = fx - lx[j], dy = fy - ly[j], dz = fz - lz[j];
      d2f[j] = dx * dx + dy * dy + dz * dz;
    }
    std::uint32_t survivors = 0;
    for (std::uint32_t j = 0; j < size; ++j) {  // branch-free compaction
      pass[survivors] = j;
      survivors += d2f[j] <= threshold;
    }
    const double px = x_[p], py = y_[p], pz = z_[p];
    for (std::uint32_t s = 0; s < survivors; ++s) {
      const std::uint32_t j = pass[s];
      heap_push(heap_d(a), heap_i(a), sc_.fill[a], K_, squared_distance(px, py, pz, lx[j], ly[j], lz[j]),
                leaf.begin + j);
    }
  }

  const std::vector<KdTree3::Node>& nodes_;
  const float *x_, *y_, *z_;  // tree-order coordinates
  std::size_t leaf_;          // the leaf holding the block's queries
  std::uint32_t first_, count_, K_;  // the block's first tree slot, its query count, neighbours per query
  KnnScratch& sc_;
};

// Exact k nearest neighbours of the `nq` tree slots starting at `first`, which all lie in leaf `li`; K results
// per query written to out_d / out_i (max-heap order). Scalar code for any CPU; also the AVX-512 kernel's
// fallback for queries with too many near-ties.
void knn_block_portable(const KdTree3& t, std::size_t li, std::uint32_t first, std::uint32_t nq, std::uint32_t K,
                        KnnScratch& sc, double* out_d, std::uint32_t* out_i) {
  PortableKnnBlock block(t, li, first, nq, K, sc);
  block.search();
  block.write(out_d, out_i);
}

// The SIMD kernels' per-query lists (see below).
constexpr std::uint32_t kExtra = 3;            // list slots beyond K, room for near-ties
constexpr std::uint32_t kExtraTied = 11;       // the same where near-ties are common (see widen_if_tied)
constexpr std::uint32_t kMaxList = 64;         // K + kExtra at most; larger K uses the portable code

#ifdef PSA_HAVE_X86_SIMD
// GCC 12's own intrinsics (_mm512_max_ps, _mm512_reduce_max_ps) start from _mm512_undefined_ps(), which its
// -W(maybe-)uninitialized reports as a use of an uninitialised value; a known false positive.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
// The AVX-512 kernel answers 16 queries of a leaf at once, one per lane. Each lane keeps its K + kExtra
// nearest candidates sorted by float squared distance; a candidate point is inserted only if some lane has it
// within its current threshold (the K-th float distance times 1 + 8e-6), which after the first few leaves
// skips most points with one compare. At the end each query has every point whose float distance is within
// that threshold (unless more than K + kExtra are, then the portable code answers it); the float error of
// ~3e-7 is far inside the margin, so the exact K nearest are among them, and their double distances decide.
constexpr float kListMargin = 1.0f + 8e-6f;    // relative, far above the float error of ~3e-7
constexpr float kListFloor = 1e-30f;           // m^2; below this float underflow is no longer negligible

// The lists of one chunk of queries, with what the width-independent driver (knn_leaf_simd) needs from them:
//   reset(qx, qy, qz)  start a chunk (W query coordinates);   scan(X, Y, Z, begin, end)  offer points to the lists,
//   true once every list is all zeros;   thresholds(th)  the lanes' thresholds;   bound()  the largest, as double;
//   store(sv, sid)  the lists, slot-major ([slot][lane]).
struct Avx512Block {
  static constexpr std::uint32_t W = 16;
  __m512 qx, qy, qz;
  __m512 s[kMaxList];        // per lane: ascending float squared distances
  __m512i si[kMaxList];      // per lane: the tree slots of those distances
  __m512 th;                 // per lane: insertion threshold
  std::uint32_t KE = 0, K = 0;
  std::uint32_t filled = 0;  // finite entries per list (the same in every lane: see scan)
  std::uint64_t queries = 0, fallbacks = 0;  // for widen_if_tied

  __attribute__((target("avx512f"))) void reset(const float* x, const float* y, const float* z) {
    qx = _mm512_loadu_ps(x), qy = _mm512_loadu_ps(y), qz = _mm512_loadu_ps(z);
    const __m512 inf = _mm512_set1_ps(std::numeric_limits<float>::infinity());
    for (std::uint32_t i = 0; i < KE; ++i) s[i] = inf, si[i] = _mm512_set1_epi32(-1);
    th = inf;
    filled = 0;
  }
  __attribute__((target("avx512f"))) bool scan(const float* X, const float* Y, const float* Z, std::uint32_t begin,
                                               std::uint32_t end) {
    const __m512 margin = _mm512_set1_ps(kListMargin), floor = _mm512_set1_ps(kListFloor);
    const std::uint32_t last = KE - 1, kth = K - 1;
    for (std::uint32_t j = begin; j < end; ++j) {
      const __m512 dx = _mm512_sub_ps(qx, _mm512_set1_ps(X[j]));
      const __m512 dy = _mm512_sub_ps(qy, _mm512_set1_ps(Y[j]));
      const __m512 dz = _mm512_sub_ps(qz, _mm512_set1_ps(Z[j]));
      const __m512 d = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)), _mm512_mul_ps(dz, dz));
      if (!_mm512_cmp_ps_mask(d, th, _CMP_LE_OQ)) continue;
      // Insertion from the back of the sorted lists: slot i takes s[i-1] where d is below it, d where d falls
      // between s[i-1] and s[i], and keeps s[i] otherwise; the first slot where no lane's d is below s[i-1]
      // ends it, as nothing in front moves. While the lists fill, every candidate enters every lane (anything
      // beats the inf slots), so all lanes hold `filled` finite entries and the insertion starts there.
      const __m512i dj = _mm512_set1_epi32(static_cast<int>(j));
      const std::uint32_t start = std::min(filled, last);
      filled += filled < KE;
      __mmask16 lt = _mm512_cmp_ps_mask(d, s[start], _CMP_LT_OQ);
      for (std::uint32_t i = start; lt; --i) {
        __m512 v = _mm512_mask_blend_ps(lt, s[i], d);
        __m512i vi = _mm512_mask_blend_epi32(lt, si[i], dj);
        __mmask16 prev = 0;
        if (i > 0) {
          prev = _mm512_cmp_ps_mask(d, s[i - 1], _CMP_LT_OQ);
          v = _mm512_mask_blend_ps(prev, v, s[i - 1]);
          vi = _mm512_mask_blend_epi32(prev, vi, si[i - 1]);
        }
        s[i] = v, si[i] = vi;
        // The threshold follows the k-th entry, taken from the register rather than the slot just stored, so
        // the next candidate's test is not behind a store-to-load forward.
        if (i == kth) th = _mm512_max_ps(_mm512_mul_ps(v, margin), floor);
        lt = prev;
      }
      if (_mm512_cmp_ps_mask(s[last], _mm512_setzero_ps(), _CMP_EQ_OQ) == 0xFFFF) return true;
    }
    return false;
  }
  __attribute__((target("avx512f"))) void thresholds(float* out) const { _mm512_storeu_ps(out, th); }
  __attribute__((target("avx512f"))) double bound() const { return double(_mm512_reduce_max_ps(th)); }
  __attribute__((target("avx512f"))) void store(float (*sv)[W], std::uint32_t (*sid)[W]) const {
    for (std::uint32_t i = 0; i < KE; ++i) _mm512_storeu_ps(sv[i], s[i]), _mm512_storeu_si512(sid[i], si[i]);
  }
};

// The same lists with AVX2: 8 lanes, so a leaf of 16 is answered as two chunks of 8.
struct Avx2Block {
  static constexpr std::uint32_t W = 8;
  __m256 qx, qy, qz;
  __m256 s[kMaxList];
  __m256i si[kMaxList];
  __m256 th;
  std::uint32_t KE = 0, K = 0;
  std::uint32_t filled = 0;
  std::uint64_t queries = 0, fallbacks = 0;

  __attribute__((target("avx2"))) void reset(const float* x, const float* y, const float* z) {
    qx = _mm256_loadu_ps(x), qy = _mm256_loadu_ps(y), qz = _mm256_loadu_ps(z);
    const __m256 inf = _mm256_set1_ps(std::numeric_limits<float>::infinity());
    for (std::uint32_t i = 0; i < KE; ++i) s[i] = inf, si[i] = _mm256_set1_epi32(-1);
    th = inf;
    filled = 0;
  }
  __attribute__((target("avx2"))) bool scan(const float* X, const float* Y, const float* Z, std::uint32_t begin,
                                            std::uint32_t end) {
    const __m256 margin = _mm256_set1_ps(kListMargin), floor = _mm256_set1_ps(kListFloor);
    const std::uint32_t last = KE - 1, kth = K - 1;
    for (std::uint32_t j = begin; j < end; ++j) {
      const __m256 dx = _mm256_sub_ps(qx, _mm256_set1_ps(X[j]));
      const __m256 dy = _mm256_sub_ps(qy, _mm256_set1_ps(Y[j]));
      const __m256 dz = _mm256_sub_ps(qz, _mm256_set1_ps(Z[j]));
      const __m256 d = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
      if (!_mm256_movemask_ps(_mm256_cmp_ps(d, th, _CMP_LE_OQ))) continue;
      const __m256 dj = _mm256_castsi256_ps(_mm256_set1_epi32(static_cast<int>(j)));
      const std::uint32_t start = std::min(filled, last);
      filled += filled < KE;
      __m256 lt = _mm256_cmp_ps(d, s[start], _CMP_LT_OQ);
      for (std::uint32_t i = start; _mm256_movemask_ps(lt); --i) {
        __m256 v = _mm256_blendv_ps(s[i], d, lt);
        __m256 vi = _mm256_blendv_ps(_mm256_castsi256_ps(si[i]), dj, lt);
        __m256 prev = _mm256_setzero_ps();
        if (i > 0) {
          prev = _mm256_cmp_ps(d, s[i - 1], _CMP_LT_OQ);
          v = _mm256_blendv_ps(v, s[i - 1], prev);
          vi = _mm256_blendv_ps(vi, _mm256_castsi256_ps(si[i - 1]), prev);
        }
        s[i] = v, si[i] = _mm256_castps_si256(vi);
        if (i == kth) th = _mm256_max_ps(_mm256_mul_ps(v, margin), floor);
        lt = prev;
      }
      if (_mm256_movemask_ps(_mm256_cmp_ps(s[last], _mm256_setzero_ps(), _CMP_EQ_OQ)) == 0xFF) return true;
    }
    return false;
  }
  __attribute__((target("avx2"))) void thresholds(float* out) const { _mm256_storeu_ps(out, th); }
  __attribute__((target("avx2"))) double bound() const {
    alignas(32) float v[8];
    _mm256_store_ps(v, th);
    return double(*std::max_element(v, v + 8));
  }
  __attribute__((target("avx2"))) void store(float (*sv)[W], std::uint32_t (*sid)[W]) const {
    for (std::uint32_t i = 0; i < KE; ++i)
      _mm256_storeu_ps(sv[i], s[i]), _mm256_storeu_si256(reinterpret_cast<__m256i*>(sid[i]), si[i]);
  }
};

// Answers the queries of leaf `li` in chunks of Block::W, one per lane: the chunk's own leaf first, then a climb
// over its ancestors searching each sibling subtree (nearer child first, float box distances), until the
// lanes' thresholds lie inside the ancestor's box. Then, per query, the exact double distances of its list
// entries within the threshold decide the K nearest (or the portable code, if its list may have overflowed).
// This part is scalar and the same for every width; the blocks' member functions hold the vector code.
template <class Block>
void knn_leaf_simd(const KdTree3& t, std::size_t li, std::uint32_t K, KnnScratch& sc, Block& b,
                   const KnnOutput& out) {
  constexpr std::uint32_t W = Block::W;
  const auto& nodes = t.nodes();
  const float *X = t.x().data(), *Y = t.y().data(), *Z = t.z().data();
  const KdTree3::Node& L = nodes[li];
  b.K = K;
  DistanceNodeStack stack;
  for (std::uint32_t c0 = L.begin; c0 < L.end; c0 += W) {
    const std::uint32_t nq = std::min<std::uint32_t>(W, L.end - c0);
    alignas(64) float qx[W], qy[W], qz[W], th[W];
    // The query box: the leaf's, or the chunk's own where the leaf has more points than lanes.
    FloatBox qbox = float_box(L);
    if (L.end - L.begin > W) qbox = float_box(X[c0], Y[c0], Z[c0]);
    for (std::uint32_t a = 0; a < W; ++a) {
      const std::uint32_t p = c0 + (a < nq ? a : 0);  // spare lanes repeat the first query
      qx[a] = X[p], qy[a] = Y[p], qz[a] = Z[p];
      if (L.end - L.begin > W) {
        const float c[3] = {X[p], Y[p], Z[p]};
        for (int k = 0; k < 3; ++k) qbox.lo[k] = std::min(qbox.lo[k], c[k]), qbox.hi[k] = std::max(qbox.hi[k], c[k]);
      }
    }
    b.reset(qx, qy, qz);
    // The pruning bound R is the largest lane threshold, widened by 1e-6; a box whose float distance exceeds
    // float_bound(R) holds no point whose float distance could still pass a threshold.
    const bool saturated = b.scan(X, Y, Z, L.begin, L.end);
    double R = b.bound() * (1 + 1e-6);
    float Rf = float_bound(R);
    if (!saturated)
      climb_from_leaf(
          nodes, static_cast<std::int32_t>(li), qbox, stack,
          [&](const KdTree3::Node& A) {
            b.thresholds(th);
            for (std::uint32_t a = 0; a < nq; ++a) {
              const double in = inner_dist(A, qx[a], qy[a], qz[a]);
              if (in * in < double(th[a]) * (1 + 1e-6)) return false;
            }
            return true;
          },
          [&](std::int32_t, float box) { return box > Rf; },
          [&](std::int32_t id) {
            if (b.scan(X, Y, Z, nodes[id].begin, nodes[id].end)) return true;  // saturated: nothing can change
            R = b.bound() * (1 + 1e-6);
            Rf = float_bound(R);
            return false;
          });
    alignas(64) float sv[kMaxList][W];
    alignas(64) std::uint32_t sid[kMaxList][W];
    b.store(sv, sid);
    b.thresholds(th);
    sc.out_d.resize(K), sc.out_i.resize(K);
    for (std::uint32_t a = 0; a < nq; ++a) {
      const float tf = th[a];
      ++b.queries;
      if (!(sv[b.KE - 1][a] > tf)) {  // the list may have dropped a point within the threshold
        ++b.fallbacks;
        knn_block_portable(t, li, c0 + a, 1, K, sc, sc.out_d.data(), sc.out_i.data());
        out.store(c0 + a, sc.out_d.data(), sc.out_i.data());
        continue;
      }
      double cd[kMaxList];
      std::uint32_t ci[kMaxList];
      std::uint32_t m = 0;
      for (std::uint32_t i = 0; i < b.KE && sv[i][a] <= tf; ++i) {
        const std::uint32_t j = sid[i][a];
        const double d = squared_distance(qx[a], qy[a], qz[a], X[j], Y[j], Z[j]);
        std::uint32_t p = m++;  // insertion sort: the float order is nearly the double order
        while (p > 0 && cd[p - 1] > d) cd[p] = cd[p - 1], ci[p] = ci[p - 1], --p;
        cd[p] = d, ci[p] = j;
      }
      std::reverse(cd, cd + K), std::reverse(ci, ci + K);  // descending: a max-heap
      out.store(c0 + a, cd, ci);
    }
  }
}
#pragma GCC diagnostic pop
#endif

}  // namespace

bool KdTree3::avx512_available() {
#ifdef PSA_HAVE_X86_SIMD
  return __builtin_cpu_supports("avx512f");
#else
  return false;
#endif
}

bool KdTree3::avx2_available() {
#ifdef PSA_HAVE_X86_SIMD
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

namespace {

// Data with many exact ties (e.g. nuScenes, where ~18 % of the rows repeat another's coordinates) overflow the
// k + 3 lists often, and each overflow costs a portable search. Past 2 % of the first 2000 queries the lists
// grow to k + 11 for the rest of the cloud (more slots cost ~6 % where ties are rare). Only speed depends on it.
template <class Block>
void widen_if_tied(Block& b) {
  if (b.KE == b.K + kExtra && b.queries >= 2000 && b.fallbacks * 50 > b.queries)
    b.KE = std::min(b.K + kExtraTied, kMaxList);
}

void knn_all_leaves(const KdTree3& t, KdTree3::KnnKernel kernel, const KnnOutput& out) {
  using Kernel = KdTree3::KnnKernel;
  const std::uint32_t n = t.size(), K = out.K;
  if (kernel == Kernel::avx512 && !KdTree3::avx512_available())
    throw Error("the AVX-512 kNN kernel was requested but this CPU (or build) has no AVX-512F");
  if (kernel == Kernel::avx2 && !KdTree3::avx2_available())
    throw Error("the AVX2 kNN kernel was requested but this CPU (or build) has no AVX2");
  if (n == 0) return;
  KnnScratch sc;
  // The SIMD lists need K + kExtra slots, and every query needs K real points (fewer points than K: portable).
  const bool fits = K + kExtra <= kMaxList && n >= K;
  if (kernel == Kernel::automatic)
    kernel = !fits ? Kernel::portable
                   : (KdTree3::avx512_available() ? Kernel::avx512
                                                  : (KdTree3::avx2_available() ? Kernel::avx2 : Kernel::portable));
  if (!fits) kernel = Kernel::portable;
#ifdef PSA_HAVE_X86_SIMD
  std::unique_ptr<Avx512Block> block512;
  std::unique_ptr<Avx2Block> block256;
  if (kernel == Kernel::avx512) block512 = std::make_unique<Avx512Block>(), block512->KE = K + kExtra;
  if (kernel == Kernel::avx2) block256 = std::make_unique<Avx2Block>(), block256->KE = K + kExtra;
#endif
  const auto& nodes = t.nodes();
  for (std::size_t li = 0; li < nodes.size(); ++li) {
    const KdTree3::Node& L = nodes[li];
    if (!L.leaf()) continue;
#ifdef PSA_HAVE_X86_SIMD
    if (kernel == Kernel::avx512) {
      knn_leaf_simd(t, li, K, sc, *block512, out);
      widen_if_tied(*block512);
      continue;
    }
    if (kernel == Kernel::avx2) {
      knn_leaf_simd(t, li, K, sc, *block256, out);
      widen_if_tied(*block256);
      continue;
    }
#endif
    const std::uint32_t nq = L.end - L.begin;
    sc.out_d.resize(std::size_t{nq} * K), sc.out_i.resize(std::size_t{nq} * K);
    knn_block_portable(t, li, L.begin, nq, K, sc, sc.out_d.data(), sc.out_i.data());
    for (std::uint32_t a = 0; a < nq; ++a)
      out.store(L.begin + a, &sc.out_d[std::size_t{a} * K], &sc.out_i[std::size_t{a} * K]);
  }
}

}  // namespace

void KdTree3::all_knn(int k, std::vector<double>& dist2, std::vector<std::uint32_t>& ids, KnnKernel kernel) const {
  const auto K = static_cast<std::uint32_t>(std::max(k, 1));
  dist2.resize(std::size_t{size()} * K), ids.resize(std::size_t{size()} * K);
  knn_all_leaves(*this, kernel, {dist2.data(), nullptr, ids.data(), K});
}

void KdTree3::all_knn_ids(int k, std::vector<double>& kth_dist2, std::vector<std::uint32_t>& ids,
                          KnnKernel kernel) const {
  const auto K = static_cast<std::uint32_t>(std::max(k, 1));
  kth_dist2.resize(size()), ids.resize(std::size_t{size()} * K);
  knn_all_leaves(*this, kernel, {nullptr, kth_dist2.data(), ids.data(), K});
}

}  // namespace psa::preprocess
