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

// The command line, as parsed.
struct FitboxesCli {
  std::string dataset, clusters_dir, out_dir, format_name = "auto", shard_text, summary_path;
  std::optional<std::string> method, z_range;
  std::string filters = "modest";
  bool force = false, eval = false, oracle = false;
  int aggregate = 0;
};

void add_options(CLI::App& app, FitboxesCli& c) {
  app.add_option("dataset", c.dataset, "Dataset folder, point file, or frame-list file ('-' = list on stdin)")->required();
  app.add_option("--clusters", c.clusters_dir, "Cluster cache folder written by psa-cluster (CACHE_DIR/<frame id>.clu)")
      ->required();
  app.add_option("-o,--out", c.out_dir, "Box cache folder (CACHE_DIR/<frame id>.box)")->required();
  app.add_option("--format", c.format_name, "Frame format: " + data::frame_format_choices());
  app.add_option("--method", c.method, "Box fit method (default lshape-closeness)")
      ->check(CLI::IsMember(preprocess::fit_method_names()));
  app.add_option("--filters", c.filters, "Cluster filter preset: modest (default, the paper), psa (reference code), none")
      ->check(CLI::IsMember(preprocess::cluster_filter_preset_names()));
  app.add_option("--z-range", c.z_range, "Box bottom: cluster (its own z extent, default) or ground (local ground)")
      ->check(CLI::IsMember({"cluster", "ground"}));
  app.add_option("--shard", c.shard_text, "Process only shard I of N (I/N, 0-based): for Slurm arrays and xargs -P");
  app.add_flag("--force", c.force, "Recompute frames whose box cache is up to date");
  app.add_flag("--eval", c.eval,
               "Score boxes against GT boxes where a frame has them (sequences/XX/boxes/*.json, <name>.boxes.json, KITTI label_2 + calib)");
  app.add_flag("--oracle-gt", c.oracle,
               "Write the GT boxes instead of the fitted ones (each to the cluster holding its points; the rest rejected): "
               "the oracle targets of docs/experiments.md; every frame needs a GT boxes file");
  app.add_option("--summary", c.summary_path, "Write the run summary as JSON to this file");
  app.add_option("--aggregate", c.aggregate,
                 "Fit each static object's box on its clusters of frames up to K apart (poses.txt needed; docs/boxes.md)")
      ->check(CLI::Range(0, 1000));
}

// Parameters: preset, config files and --set, then explicit options.
preprocess::FitboxesOptions resolve_options(const FitboxesCli& c, const cli::CommonOptions& common) {
  preprocess::FitboxesOptions options;
  options.clusters_dir = c.clusters_dir, options.out_dir = c.out_dir;
  options.force = c.force, options.eval = c.eval, options.oracle = c.oracle;
  preprocess::FrameBoxesParams& params = options.params;
  params.filters = preprocess::cluster_filter_preset(c.filters);
  params.filter_preset = c.filters;
  auto sections = preprocess::bind_params(params);
  sections.emplace_back("aggregate.", preprocess::bind_params(options.aggregation));
  config::Params::apply_sections(common.config_tree(), sections);
  if (c.method) params.fit.method = *c.method;
  if (c.z_range) params.fit.z_range = *c.z_range;
  if (c.aggregate > 0) options.aggregation.window = c.aggregate;
  return options;
}

// The run report on stderr, the evaluation table, and the JSON summary file; the exit status.
int report(const FitboxesCli& c, const preprocess::FitboxesOptions& options, const preprocess::FitboxesResult& result,
           bool quiet) {
  const auto& run = result.report;
  if (!quiet || run.failed) std::fputs(run.to_text().c_str(), stderr);
  if (c.eval && !quiet)
    for (const auto& [cls, s] : result.eval)
      std::fprintf(stderr, "eval %-14s %4zu objects: median BEV IoU %.3f, yaw error %.2f deg (mod 180), %.2f deg (mod 90)\n",
                   cls.c_str(), s.objects, s.median_iou, s.median_yaw_180_deg, s.median_yaw_90_deg);
  if (!c.summary_path.empty()) {
    nlohmann::json j = run.to_json();
    j["tool"] = "psa-fitboxes";
    j["dataset"] = c.dataset;
    j["clusters"] = c.clusters_dir;
    j["out"] = c.out_dir;
    j["method"] = options.params.fit.method;
    j["filters"] = options.params.filter_preset;
    j["params_hash"] = to_hex(result.params_hash);
    if (c.eval) j["eval"] = summary_json(result.eval);
    write_file_atomic(c.summary_path, j.dump(2) + "\n");
  }
  return run.failed ? 1 : 0;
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
  FitboxesCli c;
  add_options(app, c);
  return cli::run(app, argc, argv, common, [&]() -> int {
    data::DiscoveryParams dp;
    dp.format = data::parse_frame_format(c.format_name);
    const auto frames = data::discover_frames(c.dataset, dp);
    if (frames.empty()) throw Error("no frames to process", {c.dataset, ""});
    const preprocess::FitboxesOptions options = resolve_options(c, common);
    const auto result =
        preprocess::run_fitboxes(frames, options, preprocess::batch_options_from_cli("psa-fitboxes", common, c.shard_text));
    return report(c, options, result, common.quiet);
  });
}
