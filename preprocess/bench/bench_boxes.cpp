// Box fitting speed on the real frames, with the reference HDBSCAN clusters of ../shared/reference/oracle as
// input: every cluster of a frame fitted by each method on one thread (median of N runs), beside the
// Python reference figure (PSA-SSL's closeness_rectangle: 3-35 ms per cluster on these frames). Also the
// whole per-frame stage (grouping, local-ground index, fitting, filters) and a check that the fast L-shape
// search returned what the exhaustive one does.
// Usage: bench_boxes [SHARED_DIR] [--runs N] [--eps E]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/frame.hpp"
#include "psa/preprocess/boxes/box_fit.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"
#include "psa/preprocess/boxes/lshape_fit.hpp"

namespace fs = std::filesystem;
using namespace psa;

namespace {

std::vector<std::int32_t> read_i32(const fs::path& p) {
  const std::string b = read_file(p);
  std::vector<std::int32_t> v(b.size() / 4);
  std::memcpy(v.data(), b.data(), v.size() * 4);
  return v;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

struct Cluster {
  std::vector<float> x, y;
};

// A frame's reference clusters, as x/y arrays; `clustered` counts their points.
std::vector<Cluster> clusters_of(const data::Frame& frame, const std::vector<std::int32_t>& labels, std::size_t& clustered) {
  std::map<std::int32_t, Cluster> by_id;
  clustered = 0;
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] >= 0 && frame.cloud.is_finite(i)) {
      by_id[labels[i]].x.push_back(frame.cloud.x[i]);
      by_id[labels[i]].y.push_back(frame.cloud.y[i]);
      ++clustered;
    }
  std::vector<Cluster> clusters;
  for (auto& [id, c] : by_id) clusters.push_back(std::move(c));
  return clusters;
}

// Every cluster fitted by one method; for the L-shape methods also the angles evaluated per cluster and a count
// (added to `mismatches`) of clusters where the fast search's angle differs from the exhaustive one's.
void bench_method(const std::string& name, const std::string& method, const std::vector<Cluster>& clusters,
                  std::size_t clustered, int runs, int& mismatches) {
  const double n = static_cast<double>(clusters.size());
  preprocess::BoxFitParams fp;
  fp.method = method;
  preprocess::BoxFitter fitter(fp);
  const RunTimes t = time_runs(runs, 0, [&] {
    for (const auto& c : clusters) fitter.fit_rectangle(c.x, c.y);
  });
  std::string angles = "-";
  if (method.rfind("lshape", 0) == 0) {
    preprocess::LShapeFitter fast(fp.lshape());
    auto ep = fp.lshape();
    ep.exhaustive = true;
    preprocess::LShapeFitter slow(ep);
    long evaluations = 0;
    for (const auto& c : clusters) {
      const auto a = fast.fit(c.x, c.y), b = slow.fit(c.x, c.y);
      evaluations += a.evaluations;
      if (a.angle_index != b.angle_index) ++mismatches;
    }
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f", evaluations / n);
    angles = buf;
  }
  char ref_text[32] = "-";
  if (method == "lshape-closeness") std::snprintf(ref_text, sizeof ref_text, "%.0f-%.0f", 3 * n, 35 * n);
  std::printf("%-36s %8zu %7zu | %-16s %9.2f %7.2f %10.1f %12s %11s\n", name.c_str(), clusters.size(), clustered,
              method.c_str(), t.median_ms, t.min_ms, 1000 * t.median_ms / n, ref_text, angles.c_str());
}

// The whole stage as psa-fitboxes runs it (default parameters: lshape-closeness, modest filters).
void bench_stage(const std::string& name, const data::Frame& frame, const std::vector<std::int32_t>& labels,
                 std::size_t clustered, int runs) {
  preprocess::FrameBoxesParams params;
  preprocess::FrameBoxer boxer(params);
  preprocess::FrameBoxes last;
  std::vector<double> group, ground, fit, filter;
  const RunTimes stage = time_runs(runs, 0, [&] {
    last = boxer.run(frame.cloud, labels);
    group.push_back(last.ms_group);
    ground.push_back(last.ms_ground);
    fit.push_back(last.ms_fit);
    filter.push_back(last.ms_filter);
  });
  std::printf("%-36s %8zu %7zu | %-16s %9.2f %7.2f   medians: group %.2f, ground index %.2f, fit %.2f, filters %.2f; "
              "%zu accepted\n",
              name.c_str(), last.records.size(), clustered, "whole stage", stage.median_ms, stage.min_ms,
              median(group), median(ground), median(fit), median(filter), last.accepted);
}

}  // namespace

int main(int argc, char** argv) {
  fs::path shared = "../shared";
  int runs = 21;
  std::string eps = "0.25";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) runs = std::max(1, std::stoi(argv[++i]));
    else if (a == "--eps" && i + 1 < argc) eps = argv[++i];
    else shared = a;
  }
  const fs::path real = shared / "data/real", oracle = shared / "reference/oracle";
  const std::vector<std::pair<std::string, std::string>> frames = {
      {"semkitti_00_000000", "semkitti_00_000000.bin"}, {"semkitti_00_000001", "semkitti_00_000001.bin"},
      {"semkitti_00_000002", "semkitti_00_000002.bin"}, {"kitti_obj_000008_fov", "kitti_obj_000008_fov.bin"},
      {"nuscenes_LIDAR_TOP_1532402927647951", "nuscenes_LIDAR_TOP_1532402927647951.pcd.bin"},
      {"ouster128_000000", "ouster128_000000.bin"}};
  std::printf("Box fitting, one thread, reference HDBSCAN clusters (eps %s); ms = median of %d runs\n", eps.c_str(), runs);
  std::printf("Python reference (closeness_rectangle, 0.1 deg, 901 angles): 3-35 ms per cluster\n\n");
  std::printf("%-36s %8s %7s | %-16s %9s %7s %10s %12s %11s\n", "frame", "clusters", "points", "method",
              "ms/frame", "min ms", "us/cluster", "ref ms/frame", "angles/clu");
  int mismatches = 0;
  for (const auto& [name, file] : frames) {
    const fs::path points = real / file, labels_file = oracle / (name + ".hdbscan_eps" + eps + ".i32");
    if (!fs::exists(points) || !fs::exists(labels_file)) {
      std::printf("%-36s (missing %s)\n", name.c_str(), fs::exists(points) ? labels_file.c_str() : points.c_str());
      continue;
    }
    data::FrameRef ref;
    ref.points = points;
    const data::Frame frame = data::read_frame(ref);
    const auto labels = read_i32(labels_file);
    if (labels.size() != frame.cloud.size()) {
      std::printf("%-36s labels have %zu entries, cloud %zu points\n", name.c_str(), labels.size(), frame.cloud.size());
      continue;
    }
    std::size_t clustered = 0;
    const std::vector<Cluster> clusters = clusters_of(frame, labels, clustered);
    for (const std::string& method : preprocess::fit_method_names())
      bench_method(name, method, clusters, clustered, runs, mismatches);
    bench_stage(name, frame, labels, clustered, runs);
  }
  std::printf("\nfast vs exhaustive L-shape search: %d clusters with a different angle\n", mismatches);
  return mismatches == 0 ? 0 : 1;
}
