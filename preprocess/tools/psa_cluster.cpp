// psa-cluster: ground segmentation (Patchwork++) + HDBSCAN over a dataset, one binary cluster cache per frame
// (docs/clustering.md). Resumable, shardable, deterministic for any --jobs.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/memory.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/preprocess/batch/batch_runner.hpp"
#include "psa/preprocess/cluster/cluster_pipeline.hpp"
#include "psa/preprocess/cluster/rand_index.hpp"
#include "psa/preprocess/ground/ground_eval.hpp"

namespace fs = std::filesystem;
using namespace psa;

namespace {

// Restricts `frames` to the ids or paths listed in `list` ("-" = stdin); unknown entries are errors.
std::vector<data::FrameRef> select_frames(const std::vector<data::FrameRef>& frames, const std::string& list) {
  std::ifstream file;
  std::istream* in = &std::cin;
  if (list != "-") {
    file.open(list);
    if (!file) throw Error("cannot open frame list", {list, ""});
    in = &file;
  }
  std::set<std::string> wanted;
  std::vector<std::string> order;
  for (std::string line; std::getline(*in, line);) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const auto e = line.find_last_not_of(" \t\r");
    wanted.insert(line.substr(b, e - b + 1));
  }
  std::vector<data::FrameRef> out;
  std::set<std::string> matched;
  for (const auto& f : frames) {
    for (const std::string& key : {f.id, f.points.string(), fs::weakly_canonical(f.points).string()}) {
      if (wanted.count(key)) {
        out.push_back(f);
        matched.insert(key);
        break;
      }
    }
  }
  for (const auto& w : wanted) {
    bool found = matched.count(w) > 0;
    if (!found && fs::exists(w)) {
      const auto c = fs::weakly_canonical(w).string();
      for (const auto& f : out)
        if (fs::weakly_canonical(f.points).string() == c) found = true;
    }
    if (!found) throw UsageError("frame list entry '" + w + "' is not a frame of the dataset", {list, ""});
  }
  return out;
}

}  // namespace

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
    if (!frames_list.empty()) frames = select_frames(frames, frames_list);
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
    params.ground.validate();
    params.cluster.validate();
    const std::string canonical = params.canonical_text();
    const std::uint64_t params_hash = cache::hash_params(canonical);
    log::debug("parameters:\n" + canonical);

    auto bo = preprocess::batch_options_from_cli("psa-cluster", common, shard_text);
    bo.sequential_units = !params.stateless_ground;

    std::vector<preprocess::PatchworkPP> estimators;
    for (int w = 0; w < bo.jobs; ++w) estimators.emplace_back(params.ground);
    std::vector<std::string> last_sequence(bo.jobs, "\x01");
    const auto& semkitti = data::learning_map("semantickitti");
    preprocess::GroundEvalParams gep;
    gep.ground_classes = semkitti.ground_raw_ids();

    auto report = preprocess::run_batch(frames, bo, [&](const data::FrameRef& ref, int w) {
      preprocess::FrameOutcome o;
      auto& est = estimators[w];
      if (!params.stateless_ground && preprocess::sequence_of(ref.id) != last_sequence[w]) {
        est.reset();  // a new sequence starts with fresh A-GLE state
        last_sequence[w] = preprocess::sequence_of(ref.id);
      }
      const fs::path cache_file = data::cache_path(out_dir, ref.id, cache::extension_of(cache::CacheKind::cluster));
      auto t0 = std::chrono::steady_clock::now();
      const FileIdentity source = file_identity(ref.points);
      const bool fresh = !force && cache::is_up_to_date(cache_file, source, params_hash);
      if (fresh && params.stateless_ground && !eval) {
        o.status = preprocess::FrameStatus::skipped;
        return o;
      }
      data::Frame frame = data::read_frame(ref);
      o.ms["read"] = psa::ms_since(t0);
      if (fresh && !eval) {
        // Stateful ground: the estimator must still see this frame so the next one gets the same state as in
        // an uninterrupted run.
        auto& cloud = frame.cloud;
        if (params.input.z_offset != 0)
          for (auto& z : cloud.z) z = static_cast<float>(z + params.input.z_offset);
        if (params.input.intensity_scale != 1)
          for (auto& v : cloud.intensity) v = static_cast<float>(v * params.input.intensity_scale);
        est.set_stateless(false);
        est.estimate(cloud);
        o.status = preprocess::FrameStatus::skipped;
        return o;
      }
      auto result = preprocess::cluster_frame(frame.cloud, est, params);
      o.ms["ground"] = result.ms_ground;
      o.ms["cluster"] = result.ms_cluster;
      if (!fresh) {
        t0 = std::chrono::steady_clock::now();
        cache::Provenance prov;
        prov.source = source;
        prov.params_hash = params_hash;
        prov.metadata_json = nlohmann::json{{"tool", "psa-cluster"}, {"frame", ref.id}, {"params", canonical}}.dump();
        cache::write_cluster_cache(cache_file, result.labels, prov);
        o.ms["write"] = psa::ms_since(t0);
      } else {
        o.status = preprocess::FrameStatus::skipped;
      }
      o.stats["points"] = frame.cloud.size();
      o.stats["clusters"] = result.clusters;
      o.stats["ground_points"] = result.ground;
      o.stats["noise_points"] = result.noise;
      if (eval && frame.has_labels()) {
        const auto& lab = *frame.labels;
        std::vector<std::uint8_t> est_ground(result.labels.size());
        std::vector<std::uint32_t> raw(result.labels.size());
        for (std::size_t i = 0; i < raw.size(); ++i) {
          est_ground[i] = result.labels[i] == psa::cache::kGroundLabel;
          raw[i] = lab.semantic[i];
        }
        const auto s = preprocess::score_ground(est_ground, raw, frame.cloud.z, gep);
        o.stats["ground_f1_strict"] = s.strict.f1();
        o.stats["ground_f1_patchwork"] = s.patchwork.f1();
        if (lab.has_instances) {
          std::vector<std::int32_t> ours, gt;
          for (std::size_t i = 0; i < raw.size(); ++i)
            if (lab.instance[i] > 0 && !semkitti.is_ground(lab.semantic[i])) {
              ours.push_back(result.labels[i]);
              gt.push_back(lab.instance[i]);
            }
          if (ours.size() >= 2) o.stats["instance_ari"] = preprocess::adjusted_rand_index(ours, gt);
        }
      }
      return o;
    });

    const auto summary = report.to_json();
    if (!common.quiet || report.failed) std::fputs(report.to_text().c_str(), stderr);
    if (!summary_path.empty()) {
      nlohmann::json j = summary;
      j["tool"] = "psa-cluster";
      j["dataset"] = dataset;
      j["out"] = out_dir;
      j["params_hash"] = to_hex(params_hash);
      write_file_atomic(summary_path, j.dump(2) + "\n");
    }
    return report.failed ? 1 : 0;
  });
}
