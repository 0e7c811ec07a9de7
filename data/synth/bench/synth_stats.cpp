// Side-by-side statistics of synthetic and real frames (scripts/synth_stats.sh): for each metric the mean
// and range over the frames of each set, as a markdown table.
#include <algorithm>
#include <cstdio>
#include <tuple>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/synth/frame_stats.hpp"

namespace fs = std::filesystem;

namespace {

struct Set {
  std::string name;
  std::vector<psa::synth::FrameStats> frames;
};

// Frames of a set: .bin files, each with a .label next to it (same stem) or in ../labels/ (SemanticKITTI).
Set load(const std::string& name, const std::vector<fs::path>& bins, double intensity_scale) {
  Set s{name, {}};
  for (const auto& bin : bins) {
    psa::PointCloud cloud = psa::data::read_kitti_bin(bin);
    fs::path label = bin;
    label.replace_extension(".label");
    if (!fs::exists(label)) label = bin.parent_path().parent_path() / "labels" / (bin.stem().string() + ".label");
    std::vector<std::uint32_t> labels;
    const bool has_labels = fs::exists(label);
    if (has_labels) labels = psa::data::read_semantickitti_labels(label, static_cast<std::int64_t>(cloud.size()));
    s.frames.push_back(psa::synth::compute_frame_stats(cloud, has_labels ? &labels : nullptr, intensity_scale));
  }
  return s;
}

std::string cell(const Set& s, const std::function<double(const psa::synth::FrameStats&)>& get, const char* fmt) {
  if (s.frames.empty()) return "-";
  double lo = 1e300, hi = -1e300, sum = 0;
  for (const auto& f : s.frames) {
    const double v = get(f);
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    sum += v;
  }
  char a[64], b[64], c[64];
  std::snprintf(a, sizeof a, fmt, sum / static_cast<double>(s.frames.size()));
  std::snprintf(b, sizeof b, fmt, lo);
  std::snprintf(c, sizeof c, fmt, hi);
  return s.frames.size() == 1 ? std::string(a) : std::string(a) + " (" + b + " - " + c + ")";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Compare per-frame statistics of synthetic and real LiDAR frames", "psa-synth-stats"};
  psa::cli::CommonOptions common;
  std::string synth_dir;
  std::vector<std::string> real;
  double synth_scale = 1.0, real_scale = 1.0;
  bool per_frame = false;
  app.add_option("--synth", synth_dir, "psa-synth dataset root (every sequences/*/velodyne/*.bin)")->required();
  app.add_option("--real", real, "Real KITTI .bin files (a .label beside each is used when present)");
  app.add_option("--synth-intensity-scale", synth_scale, "Full-scale intensity of the synthetic sensor");
  app.add_option("--real-intensity-scale", real_scale, "Full-scale intensity of the real frames");
  app.add_flag("--per-frame", per_frame, "Also list points, ground share, objects and ring counts of every synthetic frame");
  psa::cli::add_common_options(app, common, false, false);
  return psa::cli::run(app, argc, argv, common, [&] {
    std::vector<fs::path> synth_bins;
    if (!fs::is_directory(fs::path(synth_dir) / "sequences"))
      throw psa::UsageError("--synth " + synth_dir + " has no sequences/ folder");
    for (const auto& seq : fs::directory_iterator(fs::path(synth_dir) / "sequences"))
      if (fs::is_directory(seq.path() / "velodyne"))
        for (const auto& f : fs::directory_iterator(seq.path() / "velodyne"))
          if (f.path().extension() == ".bin") synth_bins.push_back(f.path());
    std::sort(synth_bins.begin(), synth_bins.end());
    std::vector<fs::path> real_bins(real.begin(), real.end());
    const Set a = load("synthetic (" + std::to_string(synth_bins.size()) + " frames)", synth_bins, synth_scale);
    const Set b = load("real (" + std::to_string(real_bins.size()) + " frames)", real_bins, real_scale);
    using F = psa::synth::FrameStats;
    const std::vector<std::tuple<const char*, std::function<double(const F&)>, const char*>> rows = {
        {"points", [](const F& f) { return double(f.points); }, "%.0f"},
        {"ground share (6 classes)", [](const F& f) { return f.ground_share * 100; }, "%.1f %%"},
        {"rings", [](const F& f) { return double(f.rings); }, "%.0f"},
        {"points per ring: min", [](const F& f) { return double(f.ring_min); }, "%.0f"},
        {"points per ring: median", [](const F& f) { return double(f.ring_median); }, "%.0f"},
        {"points per ring: max", [](const F& f) { return double(f.ring_max); }, "%.0f"},
        {"separable objects (0.4 m voxel groups >= 20 pts)", [](const F& f) { return double(f.clusters); }, "%.0f"},
        {"labelled instances (>= 20 pts)", [](const F& f) { return double(f.instances); }, "%.0f"},
        {"vehicle share", [](const F& f) { return f.share_vehicle * 100; }, "%.1f %%"},
        {"building share", [](const F& f) { return f.share_building * 100; }, "%.1f %%"},
        {"vegetation share", [](const F& f) { return f.share_vegetation * 100; }, "%.1f %%"},
        {"person/cyclist share", [](const F& f) { return f.share_person * 100; }, "%.2f %%"},
        {"median range (m)", [](const F& f) { return f.range_median; }, "%.1f"},
        {"99th percentile range (m)", [](const F& f) { return f.range_p99; }, "%.1f"},
        {"mean intensity (0-1)", [](const F& f) { return f.mean_intensity; }, "%.3f"},
    };
    if (per_frame) {
      std::printf("| synthetic frame | points | ground %% | separable objects | points per ring min / median / max |\n"
                  "|---|---:|---:|---:|---:|\n");
      for (std::size_t i = 0; i < a.frames.size(); ++i) {
        const auto& f = a.frames[i];
        const std::string id = synth_bins[i].parent_path().parent_path().filename().string() + "/" + synth_bins[i].stem().string();
        std::printf("| %s | %zu | %.1f | %zu | %zu / %zu / %zu |\n", id.c_str(), f.points, f.ground_share * 100, f.clusters,
                    f.ring_min, f.ring_median, f.ring_max);
      }
      std::printf("\n");
    }
    std::printf("| metric | %s | %s |\n|---|---:|---:|\n", a.name.c_str(), b.name.c_str());
    for (const auto& [name, get, fmt] : rows)
      std::printf("| %s | %s | %s |\n", name, cell(a, get, fmt).c_str(), cell(b, get, fmt).c_str());
    return 0;
  });
}
