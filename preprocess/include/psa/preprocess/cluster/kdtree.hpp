#pragma once
// A static 3-D KD-tree over a point subset, built for the all-points queries HDBSCAN makes (k nearest
// neighbours of every point, nearest point of another component). Points are copied once into tree order
// (structure of arrays) so that leaves are contiguous in memory.
#include <cstdint>
#include <vector>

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

 private:
  struct BuildPoint;  // a point during the build (kdtree.cpp)
  struct Box;         // a bounding box during the build
  std::int32_t build(BuildPoint* pts, std::uint64_t* keys, std::uint64_t* tmp, const float* xyz, std::uint32_t begin,
                     std::uint32_t end, std::uint32_t leaf_size, const Box& box);
  std::vector<float> x_, y_, z_;
  std::vector<std::uint32_t> index_;
  std::vector<Node> nodes_;
};

// The one distance formula every HDBSCAN stage (and its brute-force test) uses, so results agree bit for bit.
// The sources that use it are compiled with -ffp-contract=off: a fused multiply-add (which GCC would emit inside
// the AVX-512 kernel) rounds differently.
inline double squared_distance(double ax, double ay, double az, double bx, double by, double bz) {
  const double dx = ax - bx, dy = ay - by, dz = az - bz;
  return dx * dx + dy * dy + dz * dz;
}

}  // namespace psa::preprocess
