// HDBSCAN on the reference non-ground points of each real frame: our seconds beside the reference's
// (scikit-learn-contrib hdbscan 0.8.40, ../shared/reference/oracle/hdbscan_results.jsonl), the adjusted Rand
// index against the reference labels, cluster counts; then the scaling over input size.
// Usage: bench_hdbscan [SHARED_DIR] [--runs N] [--only FRAME_SUBSTRING] [--eps E] [--no-scaling] [--min-samples M]
//                      [--leaf-size L] [--approx-mst] [--no-simd]
// (--only/--eps/--no-scaling select one case, e.g. for `valgrind --tool=callgrind` instruction counts;
// --min-samples tests hypotheses about the reference's core-distance convention, e.g. 19 = "20 including itself";
// --no-simd times the portable scalar code instead of the AVX-512/AVX2 kernels).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/memory.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/frame.hpp"
#include "psa/preprocess/cluster/hdbscan.hpp"
#include "psa/preprocess/cluster/kdtree.hpp"
#include "psa/preprocess/cluster/rand_index.hpp"

namespace fs = std::filesystem;
using namespace psa;

namespace {

std::vector<std::int32_t> read_i32(const fs::path& p) {
  const std::string b = read_file(p);
  std::vector<std::int32_t> v(b.size() / 4);
  std::memcpy(v.data(), b.data(), v.size() * 4);
  return v;
}

struct BenchArgs {
  fs::path shared = "../shared";
  int runs = 5;
  std::string only;
  double only_eps = -1;
  bool scaling = true, approx_mst = false, simd = true;
  int min_samples = 0, leaf_size = preprocess::HdbscanParams{}.leaf_size;
  fs::path real() const { return shared / "data/real"; }
  fs::path oracle() const { return shared / "reference/oracle"; }
};

BenchArgs parse_args(int argc, char** argv) {
  BenchArgs b;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) b.runs = std::stoi(argv[++i]);
    else if (a == "--only" && i + 1 < argc) b.only = argv[++i];
    else if (a == "--eps" && i + 1 < argc) b.only_eps = std::stod(argv[++i]);
    else if (a == "--no-scaling") b.scaling = false;
    else if (a == "--approx-mst") b.approx_mst = true;
    else if (a == "--no-simd") b.simd = false;
    else if (a == "--min-samples" && i + 1 < argc) b.min_samples = std::stoi(argv[++i]);
    else if (a == "--leaf-size" && i + 1 < argc) b.leaf_size = std::stoi(argv[++i]);
    else b.shared = a;
  }
  return b;
}

// Median wall time of `runs` calls of body, seconds.
template <class Body>
double median_seconds(int runs, Body&& body) {
  return time_runs(runs, 0, body).median_ms / 1000;
}

// The non-ground points of a frame as xyz triples, without the (0,0,0) no-return rows (the Ouster frame has 34102;
// the oracle's n_input leaves them out too, as psa-cluster does); `subset` gets their indices in the frame.
std::vector<float> nonground_xyz(const PointCloud& cloud, const std::vector<std::int32_t>& nonground,
                                 std::vector<std::uint32_t>& subset) {
  subset.clear();
  for (auto i : nonground)
    if (!(cloud.x[i] == 0 && cloud.y[i] == 0 && cloud.z[i] == 0)) subset.push_back(static_cast<std::uint32_t>(i));
  std::vector<float> xyz(3 * subset.size());
  for (std::size_t k = 0; k < subset.size(); ++k)
    xyz[3 * k] = cloud.x[subset[k]], xyz[3 * k + 1] = cloud.y[subset[k]], xyz[3 * k + 2] = cloud.z[subset[k]];
  return xyz;
}

// One oracle case (a frame at one epsilon): our median time beside the reference's, the ARI, cluster counts. A
// constant z shift (the oracle's -1.6 m for the Ouster frame) changes no distance.
void bench_case(const BenchArgs& b, const nlohmann::json& j, const fs::path& frame_file) {
  const std::string frame = j["frame"];
  const double eps = j["eps"];
  data::FrameRef ref;
  ref.points = frame_file;
  const auto fr = data::read_frame(ref);
  char epsname[16];
  std::snprintf(epsname, sizeof epsname, "%g", eps);
  const auto reflab = read_i32(b.oracle() / (frame + ".hdbscan_eps" + epsname + ".i32"));
  std::vector<std::uint32_t> subset;
  const std::vector<float> xyz = nonground_xyz(fr.cloud, read_i32(b.oracle() / (frame + ".nonground.i32")), subset);
  preprocess::HdbscanParams p;
  p.cluster_selection_epsilon = eps;
  p.min_samples = b.min_samples;
  p.leaf_size = b.leaf_size;
  p.approximate_mst = b.approx_mst;
  p.simd = b.simd;
  preprocess::HdbscanResult res;
  const double ours = median_seconds(b.runs, [&] { res = preprocess::hdbscan(xyz.data(), subset.size(), p); });
  std::vector<std::int32_t> refsub(subset.size());
  for (std::size_t k = 0; k < subset.size(); ++k) refsub[k] = reflab[subset[k]];
  const double ari = preprocess::adjusted_rand_index(res.labels, refsub);
  const double ref_s = j["seconds"];
  std::printf("%-36s %5.2f %7zu | %9.4f %9.3f %6.1fx | %6.4f | %8d %8d   (knn %.1f ms, mst %.1f ms [%d rounds, %llu "
              "searches], tree %.1f ms)\n",
              frame.c_str(), eps, subset.size(), ours, ref_s, ref_s / ours, ari, res.num_clusters,
              j["clusters"].get<int>(), res.ms_knn, res.ms_mst, res.boruvka_rounds,
              static_cast<unsigned long long>(res.boruvka_searches), res.ms_tree);
}

// Scaling: random subsets of the Ouster frame's non-ground points (the largest frame).
void bench_scaling(const BenchArgs& b) {
  data::FrameRef ref;
  ref.points = b.real() / "ouster128_000000.bin";
  const auto fr = data::read_frame(ref);
  std::vector<std::int32_t> ng;
  for (auto i : read_i32(b.oracle() / "ouster128_000000.nonground.i32"))
    if (!(fr.cloud.x[i] == 0 && fr.cloud.y[i] == 0 && fr.cloud.z[i] == 0)) ng.push_back(i);
  std::printf("\nscaling (subsets of the Ouster frame's non-ground points, eps 0.25):\n%8s %10s %14s\n", "points",
              "seconds", "us per point");
  std::mt19937_64 rng(1);
  std::vector<std::int32_t> pool = ng;
  std::shuffle(pool.begin(), pool.end(), rng);
  for (std::size_t m : {10000u, 50000u, 150000u}) {
    if (m > pool.size()) m = pool.size();
    std::vector<float> xyz(3 * m);
    for (std::size_t k = 0; k < m; ++k)
      xyz[3 * k] = fr.cloud.x[pool[k]], xyz[3 * k + 1] = fr.cloud.y[pool[k]], xyz[3 * k + 2] = fr.cloud.z[pool[k]];
    preprocess::HdbscanParams p;
    p.simd = b.simd;
    const double t = median_seconds(std::max(1, b.runs / 2), [&] { preprocess::hdbscan(xyz.data(), m, p); });
    std::printf("%8zu %10.4f %14.3f\n", m, t, 1e6 * t / m);
  }
}

}  // namespace

int main(int argc, char** argv) {
  // Per-frame working arrays (kNN lists, trees) are reused instead of faulted in again for every frame.
  psa::keep_freed_memory_for_reuse();
  const BenchArgs b = parse_args(argc, argv);
  std::ifstream jf(b.oracle() / "hdbscan_results.jsonl");
  if (!jf) {
    std::fprintf(stderr, "bench_hdbscan: %s not found\n", (b.oracle() / "hdbscan_results.jsonl").c_str());
    return 1;
  }
  const std::map<std::string, std::string> files = {
      {"semkitti_00_000000", "semkitti_00_000000.bin"}, {"semkitti_00_000001", "semkitti_00_000001.bin"},
      {"semkitti_00_000002", "semkitti_00_000002.bin"}, {"kitti_obj_000008_fov", "kitti_obj_000008_fov.bin"},
      {"nuscenes_LIDAR_TOP_1532402927647951", "nuscenes_LIDAR_TOP_1532402927647951.pcd.bin"},
      {"ouster128_000000", "ouster128_000000.bin"}};
  const char* kernel = !b.simd ? "portable (--no-simd)"
                       : preprocess::KdTree3::avx512_available() ? "AVX-512"
                       : preprocess::KdTree3::avx2_available()   ? "AVX2 (MST scans scalar)"
                                                                 : "portable (no AVX2 on this CPU)";
  std::printf("HDBSCAN min_cluster_size 20, eom, 1 thread, %s kernels; ours = median of %d runs (knn + exact MST + "
              "tree)\n", kernel, b.runs);
  std::printf("%-36s %5s %7s | %9s %9s %7s | %6s | %8s %8s\n", "frame", "eps", "points", "ours s", "ref s", "ratio",
              "ARI", "clusters", "ref");
  for (std::string line; std::getline(jf, line);) {
    if (line.empty()) continue;
    const auto j = nlohmann::json::parse(line);
    const std::string frame = j["frame"];
    if (!files.count(frame) || frame.find(b.only) == std::string::npos) continue;
    if (b.only_eps >= 0 && std::abs(j["eps"].get<double>() - b.only_eps) > 1e-9) continue;
    bench_case(b, j, b.real() / files.at(frame));
  }
  if (b.scaling) bench_scaling(b);
  return 0;
}
