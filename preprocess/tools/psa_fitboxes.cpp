// psa-fitboxes: common-sense cluster filters and box fitting over a dataset's cluster caches, one box cache
// per frame (docs/boxes.md). Resumable, shardable, deterministic for any --jobs; rejected clusters stay in
// the cache with their tag.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/memory.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/gt_boxes.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/poses.hpp"
#include "psa/preprocess/batch/batch_runner.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"
#include "psa/preprocess/boxes/temporal_aggregation.hpp"
#include "psa/preprocess/boxes/aggregation_chunks.hpp"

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
    preprocess::FrameBoxesParams params;
    params.filters = preprocess::cluster_filter_preset(filters);
    params.filter_preset = filters;
    preprocess::AggregationParams aggregation;
    auto sections = preprocess::bind_params(params);
    sections.emplace_back("aggregate.", preprocess::bind_params(aggregation));
    config::Params::apply_sections(common.config_tree(), sections);
    if (method) params.fit.method = *method;
    if (z_range) params.fit.z_range = *z_range;
    if (aggregate > 0) aggregation.window = aggregate;
    params.validate();
    aggregation.validate();
    if (aggregation.enabled() && oracle) throw UsageError("--oracle-gt writes GT boxes; --aggregate has nothing to do with them");
    const std::string canonical = params.canonical_text() + aggregation.canonical_text() + (oracle ? "oracle: gt\n" : "");
    const std::uint64_t params_hash = cache::hash_params(canonical);
    log::debug("parameters:\n" + canonical);

    auto bo = preprocess::batch_options_from_cli("psa-fitboxes", common, shard_text);
    // Aggregation needs a sequence's frames together: one unit (and shard) per sequence, frames in order.
    std::optional<preprocess::AggregationChunks> chunks;
    if (aggregation.enabled()) {
      chunks.emplace(frames, data::frame_poses(frames, true), clusters_dir, aggregation, eval);
      bo.sequential_units = true;
    }

    std::vector<preprocess::FrameBoxer> boxers;
    for (int w = 0; w < bo.jobs; ++w) boxers.emplace_back(params);
    std::mutex eval_mutex;
    std::vector<preprocess::GtMatch> all_matches;

    auto report = preprocess::run_batch(frames, bo, [&](const data::FrameRef& ref, int w) {
      preprocess::FrameOutcome o;
      const fs::path cluster_file = data::cache_path(clusters_dir, ref.id, cache::extension_of(cache::CacheKind::cluster));
      const fs::path box_file = data::cache_path(out_dir, ref.id, cache::extension_of(cache::CacheKind::box));
      if (!fs::exists(cluster_file))
        throw Error("no cluster cache for this frame (run psa-cluster first)", {cluster_file.string(), ref.id});
      auto t0 = std::chrono::steady_clock::now();
      const cache::CacheHeader cluster_header = cache::read_cache_header(cluster_file);
      if (cluster_header.kind != cache::CacheKind::cluster)
        throw Error("not a cluster cache (" + std::string(cache::kind_name(cluster_header.kind)) + " cache)",
                    {cluster_file.string(), ref.id});
      const FileIdentity source = file_identity(ref.points);
      // Boxes fitted to clusters of another version of the frame would be wrong: refuse, do not refit.
      cache::verify_source(cluster_header, source, ref.points, cluster_file);
      const std::uint64_t dependency = chunks ? chunks->dependency_of(ref.id) : cache::content_id(cluster_header);
      const auto gt_path = eval || oracle ? data::find_gt_boxes(ref) : std::nullopt;
      if (oracle && !gt_path)
        throw Error("--oracle-gt: the frame has no GT boxes file (sequences/XX/boxes/NNNNNN.json, <name>.boxes.json or KITTI label_2 + calib)",
                    {ref.points.string(), ref.id});
      const bool fresh = !force && cache::is_up_to_date(box_file, source, params_hash, dependency);
      if (fresh && !(eval && gt_path)) {
        o.status = preprocess::FrameStatus::skipped;
        return o;
      }
      preprocess::FrameBoxes result;
      std::shared_ptr<const preprocess::ChunkFrame> loaded;
      if (chunks) {
        loaded = chunks->frame(ref.id, boxers[w]);
        result = loaded->boxes;
        o.ms["read"] = psa::ms_since(t0);
      } else {
        auto own = std::make_shared<preprocess::ChunkFrame>();
        own->frame = data::read_frame(ref);
        own->clusters = cache::read_cluster_cache(cluster_file);
        cache::check_point_count(own->clusters.header, own->frame.cloud.size(), cluster_file);
        own->point_count = own->frame.cloud.size();
        o.ms["read"] = psa::ms_since(t0);
        try {
          own->boxes = boxers[w].run(own->frame.cloud, own->clusters.labels);
        } catch (const Error& e) {
          throw e.with_context({cluster_file.string(), ref.id});
        }
        result = own->boxes;
        loaded = std::move(own);
      }
      const data::Frame& frame = loaded->frame;
      const cache::ClusterCache& clusters = loaded->clusters;
      o.ms["group"] = result.ms_group;
      o.ms["ground_index"] = result.ms_ground;
      o.ms["fit"] = result.ms_fit;
      o.ms["filter"] = result.ms_filter;
      if (chunks) {
        o.stats["aggregated"] = loaded->aggregated;
        if (loaded->ms_link > 0) o.ms["aggregate_link"] = loaded->ms_link;
        if (loaded->ms_union > 0) o.ms["aggregate_union"] = loaded->ms_union;
      }
      std::optional<std::vector<data::GtBox>> gt;
      if (gt_path) gt = data::read_gt_boxes(*gt_path);
      if (oracle) {
        result.records = preprocess::oracle_gt_records(frame.cloud, clusters.labels, result.records, *gt);
        result.accepted = 0;
        result.tag_counts.clear();
        for (const auto& r : result.records) {
          result.accepted += r.accepted() ? 1 : 0;
          ++result.tag_counts[r.tag];
        }
      }
      if (!fresh) {
        t0 = std::chrono::steady_clock::now();
        cache::Provenance prov;
        prov.source = source;
        prov.params_hash = params_hash;
        prov.dependency_hash = dependency;
        prov.metadata_json = nlohmann::json{{"tool", "psa-fitboxes"}, {"frame", ref.id}, {"params", canonical}}.dump();
        cache::write_box_cache(box_file, loaded->point_count, result.records, prov);
        o.ms["write"] = psa::ms_since(t0);
      } else {
        o.status = preprocess::FrameStatus::skipped;
      }
      o.stats["clusters"] = result.records.size();
      o.stats["accepted"] = result.accepted;
      for (const auto& [tag, count] : result.tag_counts)
        if (tag != cache::kAcceptedTag) o.stats["tag_" + tag] = count;
      if (eval) {
        auto matches = preprocess::match_gt_boxes(frame.cloud, clusters.labels, result.records, *gt);
        std::size_t counted = 0;
        for (const auto& m : matches) counted += m.counted ? 1 : 0;
        o.stats["gt_objects_counted"] = counted;
        std::lock_guard<std::mutex> lock(eval_mutex);
        all_matches.insert(all_matches.end(), matches.begin(), matches.end());
      }
      return o;
    });

    const auto summary = report.to_json();
    if (!common.quiet || report.failed) std::fputs(report.to_text().c_str(), stderr);
    nlohmann::json eval_json;
    if (eval) {
      const auto classes = preprocess::summarize_matches(all_matches);
      eval_json = summary_json(classes);
      if (!common.quiet) {
        for (const auto& [cls, s] : classes)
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
      j["params_hash"] = to_hex(params_hash);
      if (eval) j["eval"] = eval_json;
      write_file_atomic(summary_path, j.dump(2) + "\n");
    }
    return report.failed ? 1 : 0;
  });
}
