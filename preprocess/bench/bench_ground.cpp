// Patchwork++ on the real SemanticKITTI frames: our ms per frame (median of N runs, one thread) beside the
// reference implementation's median from ../shared/reference/oracle/patchwork_results.jsonl, plus F1 under
// both protocols for ours and the reference, and the share of points on which the two masks agree.
// Usage: bench_ground [SHARED_DIR] [--runs N] [--preset upstream|reference-code] [--set key=value ...]
#include <algorithm>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/kitti.hpp"
#include "psa/preprocess/ground/ground_eval.hpp"
#include "psa/preprocess/ground/patchworkpp.hpp"

namespace fs = std::filesystem;
using psa::preprocess::PatchworkPP;

int main(int argc, char** argv) {
  fs::path shared = "../shared";
  int runs = 21;
  std::string preset = "upstream";
  psa::config::Tree overrides;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) runs = std::stoi(argv[++i]);
    else if (a == "--preset" && i + 1 < argc) preset = argv[++i];
    else if (a == "--set" && i + 1 < argc) overrides.apply_overrides({argv[++i]});
    else shared = a;
  }
  const fs::path real = shared / "data/real", oracle = shared / "reference/oracle";
  if (!fs::exists(real / "semkitti_00_000000.bin")) {
    std::fprintf(stderr, "bench_ground: real frames not found under %s (pass the shared dir)\n", real.c_str());
    return 1;
  }
  std::map<std::string, nlohmann::json> ref;
  {
    std::ifstream f(oracle / "patchwork_results.jsonl");
    for (std::string line; std::getline(f, line);)
      if (!line.empty()) {
        auto j = nlohmann::json::parse(line);
        ref[j["frame"].get<std::string>()] = j;
      }
  }
  std::printf("Patchwork++ ground segmentation, preset %s, 1 thread, median of %d runs\n", preset.c_str(), runs);
  std::printf("%-20s %7s | %8s %8s %6s | %7s %7s | %7s %7s | %6s\n", "frame", "points", "ours ms", "ref ms", "ratio",
              "F1s us", "F1s ref", "F1p us", "F1p ref", "agree");
  std::vector<double> all_ours, all_ref;
  for (const char* name : {"semkitti_00_000000", "semkitti_00_000001", "semkitti_00_000002"}) {
    const auto cloud = psa::data::read_kitti_bin(real / (std::string(name) + ".bin"));
    const auto labels = psa::data::read_semantickitti_labels(real / (std::string(name) + ".label"), cloud.size());
    auto params = psa::preprocess::patchworkpp_preset(preset);
    psa::preprocess::bind_params(params).apply(overrides);
    PatchworkPP pw(params);
    pw.set_stateless(true);
    psa::preprocess::GroundSegmentation seg;
    const double med = psa::time_runs(runs, 0, [&] { pw.estimate(cloud, seg); }).median_ms;
    std::vector<std::uint8_t> est(cloud.size(), 0), refmask(cloud.size(), 0);
    for (auto i : seg.ground) est[i] = 1;
    const auto sc = psa::preprocess::score_ground(est, labels, cloud.z);
    double ref_ms = 0, ref_f1s = 0, ref_f1p = 0, agree = 0;
    if (ref.count(name)) {
      ref_ms = ref[name]["ms_median"].get<double>();
      ref_f1s = ref[name]["eval"]["strict"]["F1"].get<double>();
      ref_f1p = ref[name]["eval"]["patchwork"]["F1"].get<double>();
    }
    const fs::path gfile = oracle / (std::string(name) + ".ground.i32");
    if (fs::exists(gfile)) {
      const std::string bytes = psa::read_file(gfile);
      for (std::size_t k = 0; k + 4 <= bytes.size(); k += 4) {
        std::int32_t idx;
        std::memcpy(&idx, bytes.data() + k, 4);
        if (idx >= 0 && static_cast<std::size_t>(idx) < refmask.size()) refmask[idx] = 1;
      }
      agree = psa::preprocess::mask_agreement(est, refmask);
    }
    all_ours.push_back(med);
    all_ref.push_back(ref_ms);
    std::printf("%-20s %7zu | %8.2f %8.2f %5.2fx | %7.4f %7.4f | %7.4f %7.4f | %6.4f\n", name, cloud.size(), med, ref_ms,
                med > 0 ? ref_ms / med : 0.0, sc.strict.f1(), ref_f1s, sc.patchwork.f1(), ref_f1p, agree);
  }
  std::sort(all_ours.begin(), all_ours.end());
  std::sort(all_ref.begin(), all_ref.end());
  std::printf("median over frames: ours %.2f ms, reference %.2f ms, speed-up %.2fx\n", all_ours[1], all_ref[1],
              all_ref[1] / all_ours[1]);
  return 0;
}
