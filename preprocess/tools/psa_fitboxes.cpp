// psa-fitboxes: common-sense cluster filters and box fitting over a dataset's cluster caches, one box cache
// per frame (docs/boxes.md). Resumable, shardable, deterministic for any --jobs; rejected clusters stay in
// the cache with their tag.
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/memory.hpp"
#include "psa/data/dataset.hpp"
#include "psa/preprocess/batch/batch_runner.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"
#include "psa/preprocess/boxes/fitboxes_batch.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"

namespace fs = std::filesystem;
using namespace psa;

namespace {

nlohmann::json summary_json(const std::map<std::string, preprocess::ClassSummary>& classes) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [cls, s] : classes)
    j[cls] = {{"objects", s.objects},
              {"accepted", s.accepted},
              {"median_bev_iou", s.median_iou},
              {"median_yaw_error_mod180_deg", s.median_yaw_180_deg},
              {"median_yaw_error_mod90_deg", s.median_yaw_90_deg}};
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  // Per-frame working arrays (kNN lists, trees) are reused instead of faulted in again for every frame.
  psa::keep_freed_memory_for_reuse();
  CLI::App app{"Cluster filters and box fitting over a dataset's cluster caches: one box cache per frame "
               "(docs/boxes.md)",
               "psa-fitboxes"};
  cli::CommonOptions common;
  cli::add_common_options(app, common);
  std::string dataset, clusters_dir, out_dir, format_name = "auto", shard_text, summary_path;
  std::optional<std::string> method, z_range;
  std::string filters = "modest";
  bool force = false, eval = false, oracle = false;
  app.add_option("dataset", dataset, "Dataset folder, point file, or frame-list file ('-' = list on stdin)")->required();
  app.add_option("--clusters", clusters_dir, "Cluster cache folder written by psa-cluster (CACHE_DIR/<frame id>.clu)")
      ->required();
  app.add_option("-o,--out", out_dir, "Box cache folder (CACHE_DIR/<frame id>.box)")->required();
  app.add_option("--format", format_name, "Frame format: " + data::frame_format_choices());
  app.add_option("--method", method, "Box fit method (default lshape-closeness)")
      ->check(CLI::IsMember(preprocess::fit_method_names()));
  app.add_option("--filters", filters, "Cluster filter preset: modest (default, the paper), psa (reference code), none")
      ->check(CLI::IsMember(preprocess::cluster_filter_preset_names()));
  app.add_option("--z-range", z_range, "Box bottom: cluster (its own z extent, default) or ground (local ground)")
      ->check(CLI::IsMember({"cluster", "ground"}));
  app.add_option("--shard", shard_text, "Process only shard I of N (I/N, 0-based): for Slurm arrays and xargs -P");
  app.add_flag("--force", force, "Recompute frames whose box cache is up to date");
  app.add_flag("--eval", eval,
               "Score boxes against GT boxes where a frame has them (sequences/XX/boxes/*.json, <name>.boxes.json, KITTI label_2 + calib)");
  app.add_flag("--oracle-gt", oracle,
               "Write the GT boxes instead of the fitted ones (each to the cluster holding its points; the rest rejected): "
               "the oracle targets of docs/experiments.md; every frame needs a GT boxes file");
  app.add_option("--summary", summary_path, "Write the run summary as JSON to this file");
  int aggregate = 0;
  app.add_option("--aggregate", aggregate,
                 "Fit each static object's box on its clusters of frames up to K apart (poses.txt needed; docs/boxes.md)")
      ->check(CLI::Range(0, 1000));

  return cli::run(app, argc, argv, common, [&]() -> int {
    data::DiscoveryParams dp;
    dp.format = data::parse_frame_format(format_name);
    const auto frames = data::discover_frames(dataset, dp);
    if (frames.empty()) throw Error("no frames to process", {dataset, ""});

    // Parameters: preset, config files and --set, then explicit options.
    preprocess::FitboxesOptions options;
    options.clusters_dir = clusters_dir, options.out_dir = out_dir;
    options.force = force, options.eval = eval, options.oracle = oracle;
    preprocess::FrameBoxesParams& params = options.params;
    params.filters = preprocess::cluster_filter_preset(filters);
    params.filter_preset = filters;
    auto sections = preprocess::bind_params(params);
    sections.emplace_back("aggregate.", preprocess::bind_params(options.aggregation));
    config::Params::apply_sections(common.config_tree(), sections);
    if (method) params.fit.method = *method;
    if (z_range) params.fit.z_range = *z_range;
    if (aggregate > 0) options.aggregation.window = aggregate;

    const auto result = preprocess::run_fitboxes(frames, options, preprocess::batch_options_from_cli("psa-fitboxes", common, shard_text));
    const auto& report = result.report;
    const auto summary = report.to_json();
    if (!common.quiet || report.failed) std::fputs(report.to_text().c_str(), stderr);
    nlohmann::json eval_json;
    if (eval) {
      eval_json = summary_json(result.eval);
      if (!common.quiet) {
        for (const auto& [cls, s] : result.eval)
          std::fprintf(stderr, "eval %-14s %4zu objects: median BEV IoU %.3f, yaw error %.2f deg (mod 180), %.2f deg (mod 90)\n",
                       cls.c_str(), s.objects, s.median_iou, s.median_yaw_180_deg, s.median_yaw_90_deg);
      }
    }
    if (!summary_path.empty()) {
      nlohmann::json j = summary;
      j["tool"] = "psa-fitboxes";
      j["dataset"] = dataset;
      j["clusters"] = clusters_dir;
      j["out"] = out_dir;
      j["method"] = params.fit.method;
      j["filters"] = params.filter_preset;
      j["params_hash"] = to_hex(result.params_hash);
      if (eval) j["eval"] = eval_json;
      write_file_atomic(summary_path, j.dump(2) + "\n");
    }
    return report.failed ? 1 : 0;
  });
}
