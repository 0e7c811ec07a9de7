#include "psa/preprocess/boxes/fitboxes_batch.hpp"

#include <chrono>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/gt_boxes.hpp"
#include "psa/data/poses.hpp"
#include "psa/preprocess/boxes/aggregation_chunks.hpp"

namespace psa::preprocess {

namespace fs = std::filesystem;

namespace {

class FitboxesBatch {
 public:
  FitboxesBatch(const std::vector<data::FrameRef>& frames, const FitboxesOptions& options, int jobs) : o_(options) {
    o_.params.validate();
    o_.aggregation.validate();
    if (o_.aggregation.enabled() && o_.oracle) throw UsageError("--oracle-gt writes GT boxes; --aggregate has nothing to do with them");
    canonical_ = o_.params.canonical_text() + o_.aggregation.canonical_text() + (o_.oracle ? "oracle: gt\n" : "");
    params_hash_ = cache::hash_params(canonical_);
    log::debug("parameters:\n" + canonical_);
    if (o_.aggregation.enabled()) chunks_.emplace(frames, data::frame_poses(frames, true), o_.clusters_dir, o_.aggregation, o_.eval);
    for (int w = 0; w < jobs; ++w) boxers_.emplace_back(o_.params);
  }

  bool aggregating() const { return chunks_.has_value(); }
  const std::string& canonical() const { return canonical_; }
  std::uint64_t params_hash() const { return params_hash_; }
  const std::vector<GtMatch>& matches() const { return matches_; }

  FrameOutcome process(const data::FrameRef& ref, int w) {
    FrameOutcome o;
    const fs::path cluster_file = data::cache_path(o_.clusters_dir, ref.id, cache::extension_of(cache::CacheKind::cluster));
    const fs::path box_file = data::cache_path(o_.out_dir, ref.id, cache::extension_of(cache::CacheKind::box));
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
    const std::uint64_t dependency = chunks_ ? chunks_->dependency_of(ref.id) : cache::content_id(cluster_header);
    const auto gt_path = o_.eval || o_.oracle ? data::find_gt_boxes(ref) : std::nullopt;
    if (o_.oracle && !gt_path)
      throw Error("--oracle-gt: the frame has no GT boxes file (sequences/XX/boxes/NNNNNN.json, <name>.boxes.json or KITTI label_2 + calib)",
                  {ref.points.string(), ref.id});
    const bool fresh = !o_.force && cache::is_up_to_date(box_file, source, params_hash_, dependency);
    if (fresh && !(o_.eval && gt_path)) {
      o.status = FrameStatus::skipped;
      return o;
    }
    const std::shared_ptr<const ChunkFrame> loaded = load(ref, w, cluster_file, t0, o);
    FrameBoxes result = loaded->boxes;
    const data::Frame& frame = loaded->frame;
    const cache::ClusterCache& clusters = loaded->clusters;
    o.ms["group"] = result.ms_group;
    o.ms["ground_index"] = result.ms_ground;
    o.ms["fit"] = result.ms_fit;
    o.ms["filter"] = result.ms_filter;
    if (chunks_) {
      o.stats["aggregated"] = loaded->aggregated;
      if (loaded->ms_link > 0) o.ms["aggregate_link"] = loaded->ms_link;
      if (loaded->ms_union > 0) o.ms["aggregate_union"] = loaded->ms_union;
    }
    std::optional<std::vector<data::GtBox>> gt;
    if (gt_path) gt = data::read_gt_boxes(*gt_path);
    if (o_.oracle) {
      result.records = oracle_gt_records(frame.cloud, clusters.labels, result.records, *gt);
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
      prov.params_hash = params_hash_;
      prov.dependency_hash = dependency;
      prov.metadata_json = nlohmann::json{{"tool", "psa-fitboxes"}, {"frame", ref.id}, {"params", canonical_}}.dump();
      cache::write_box_cache(box_file, loaded->point_count, result.records, prov);
      o.ms["write"] = psa::ms_since(t0);
    } else {
      o.status = FrameStatus::skipped;
    }
    o.stats["clusters"] = result.records.size();
    o.stats["accepted"] = result.accepted;
    for (const auto& [tag, count] : result.tag_counts)
      if (tag != cache::kAcceptedTag) o.stats["tag_" + tag] = count;
    if (o_.eval && gt) score(frame, clusters.labels, result.records, *gt, o);  // frames without GT boxes are not scored
    return o;
  }

 private:
  // The frame's records (fitted here, or taken from its aggregation block) and, when needed, what was read. The
  // "read" time runs from `start` to the end of reading (for a block: of processing it).
  std::shared_ptr<const ChunkFrame> load(const data::FrameRef& ref, int w, const fs::path& cluster_file, std::chrono::steady_clock::time_point start,
                                         FrameOutcome& o) {
    FrameBoxer& boxer = boxers_[static_cast<std::size_t>(w)];
    if (chunks_) {
      auto block = chunks_->frame(ref.id, boxer);
      o.ms["read"] = psa::ms_since(start);
      return block;
    }
    auto own = std::make_shared<ChunkFrame>();
    own->frame = data::read_frame(ref);
    own->clusters = cache::read_cluster_cache(cluster_file);
    cache::check_point_count(own->clusters.header, own->frame.cloud.size(), cluster_file);
    own->point_count = own->frame.cloud.size();
    o.ms["read"] = psa::ms_since(start);
    try {
      own->boxes = boxer.run(own->frame.cloud, own->clusters.labels);
    } catch (const Error& e) {
      throw e.with_context({cluster_file.string(), ref.id});
    }
    return own;
  }

  void score(const data::Frame& frame, const std::vector<std::int32_t>& labels, const std::vector<cache::BoxRecord>& records,
             const std::vector<data::GtBox>& gt, FrameOutcome& o) {
    auto matches = match_gt_boxes(frame.cloud, labels, records, gt);
    std::size_t counted = 0;
    for (const auto& m : matches) counted += m.counted ? 1 : 0;
    o.stats["gt_objects_counted"] = counted;
    std::lock_guard<std::mutex> lock(eval_mutex_);
    matches_.insert(matches_.end(), matches.begin(), matches.end());
  }

  FitboxesOptions o_;
  std::string canonical_;
  std::uint64_t params_hash_ = 0;
  std::optional<AggregationChunks> chunks_;
  std::vector<FrameBoxer> boxers_;
  std::mutex eval_mutex_;
  std::vector<GtMatch> matches_;
};

}  // namespace

FitboxesResult run_fitboxes(const std::vector<data::FrameRef>& frames, const FitboxesOptions& options, BatchOptions batch) {
  FitboxesBatch run(frames, options, batch.jobs);
  // Aggregation needs a sequence's frames together: one unit (and shard) per sequence, frames in order.
  if (run.aggregating()) batch.sequential_units = true;
  FitboxesResult result;
  result.report = run_batch(frames, batch, [&](const data::FrameRef& ref, int w) { return run.process(ref, w); });
  if (options.eval) result.eval = summarize_matches(run.matches());
  result.canonical = run.canonical();
  result.params_hash = run.params_hash();
  return result;
}

}  // namespace psa::preprocess
