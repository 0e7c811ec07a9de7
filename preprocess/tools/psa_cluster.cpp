// psa-cluster: ground segmentation (Patchwork++) + HDBSCAN over a dataset, one binary cluster cache per frame
// (docs/clustering.md). Resumable, shardable, deterministic for any --jobs.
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
#include "psa/preprocess/cluster/cluster_batch.hpp"
#include "psa/preprocess/cluster/cluster_pipeline.hpp"

namespace fs = std::filesystem;
using namespace psa;

int main(int argc, char** argv) {
  // Per-frame working arrays (kNN lists, trees) are reused instead of faulted in again for every frame.
  psa::keep_freed_memory_for_reuse();
  CLI::App app{"Ground segmentation + HDBSCAN over a dataset: one cluster cache per frame (docs/clustering.md)",
               "psa-cluster"};
  cli::CommonOptions common;
  cli::add_common_options(app, common);
  std::string dataset, out_dir, format_name = "auto", ground_preset = "reference-code", shard_text, frames_list,
                                summary_path;
  std::optional<double> eps, sensor_height;
  std::optional<int> min_cluster_size;
  bool force = false, stateful = false, eval = false;
  app.add_option("dataset", dataset, "Dataset folder, point file, or frame-list file ('-' = list on stdin)")->required();
  app.add_option("-o,--out", out_dir, "Cache folder (CACHE_DIR/<frame id>.clu)")->required();
  app.add_option("--format", format_name, "Frame format: " + data::frame_format_choices());
  app.add_option("--eps", eps, "HDBSCAN cluster_selection_epsilon, m (default per dataset: 0.25 KITTI, 0.3 nuScenes, 0.2 Waymo)");
  app.add_option("--min-cluster-size", min_cluster_size, "HDBSCAN min_cluster_size (default 20)");
  app.add_option("--ground-preset", ground_preset, "Patchwork++ preset: upstream or reference-code")
      ->check(CLI::IsMember(preprocess::patchworkpp_preset_names()));
  app.add_option("--sensor-height", sensor_height, "Sensor height above ground, m (default per dataset)");
  app.add_option("--shard", shard_text, "Process only shard I of N (I/N, 0-based): for Slurm arrays and xargs -P");
  app.add_option("--frames", frames_list, "Only these frames: a file of frame ids or paths, '-' = stdin");
  app.add_flag("--force", force, "Recompute frames whose cache is up to date");
  app.add_flag("--ground-stateful", stateful,
               "Carry Patchwork++'s A-GLE state through each sequence (frames of a sequence run in order on one worker)");
  app.add_flag("--eval", eval, "Score ground (strict/Patchwork protocols) and clusters (ARI vs GT instances) where labels exist");
  app.add_option("--summary", summary_path, "Write the run summary as JSON to this file");

  return cli::run(app, argc, argv, common, [&]() -> int {
    data::DiscoveryParams dp;
    dp.format = data::parse_frame_format(format_name);
    auto frames = data::discover_frames(dataset, dp);
    if (!frames_list.empty()) frames = data::select_frames(frames, frames_list);
    if (frames.empty()) throw Error("no frames to process", {dataset, ""});

    // Parameters: preset, per-dataset defaults, config files and --set, then explicit options.
    preprocess::ClusterPipelineParams params;
    params.ground = preprocess::patchworkpp_preset(ground_preset);
    params.ground_preset = ground_preset;
    preprocess::apply_dataset_defaults(params, data::resolve_frame_format(frames.front()));
    config::Params::apply_sections(common.config_tree(), preprocess::bind_params(params));
    if (eps) params.cluster.cluster_selection_epsilon = *eps;
    if (min_cluster_size) params.cluster.min_cluster_size = *min_cluster_size;
    if (sensor_height) params.ground.sensor_height = *sensor_height;
    if (stateful) params.stateless_ground = false;
    const preprocess::ClusterBatchOptions options{.out_dir = out_dir, .params = params, .force = force, .eval = eval};
    const auto result = preprocess::run_cluster_batch(frames, options, preprocess::batch_options_from_cli("psa-cluster", common, shard_text));
    const auto& report = result.report;
    const auto summary = report.to_json();
    if (!common.quiet || report.failed) std::fputs(report.to_text().c_str(), stderr);
    if (!summary_path.empty()) {
      nlohmann::json j = summary;
      j["tool"] = "psa-cluster";
      j["dataset"] = dataset;
      j["out"] = out_dir;
      j["params_hash"] = to_hex(result.params_hash);
      write_file_atomic(summary_path, j.dump(2) + "\n");
    }
    return report.failed ? 1 : 0;
  });
}
