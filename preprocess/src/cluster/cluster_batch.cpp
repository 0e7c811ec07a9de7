#include "psa/preprocess/cluster/cluster_batch.hpp"

#include <chrono>
#include <nlohmann/json.hpp>

#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/preprocess/cluster/rand_index.hpp"
#include "psa/preprocess/ground/ground_eval.hpp"

namespace psa::preprocess {

namespace fs = std::filesystem;

namespace {

class ClusterBatch {
 public:
  ClusterBatch(const ClusterBatchOptions& options, int jobs)
      : o_(options), last_sequence_(static_cast<std::size_t>(jobs), "\x01"), semkitti_(data::learning_map("semantickitti")) {
    o_.params.ground.validate();
    o_.params.cluster.validate();
    canonical_ = o_.params.canonical_text();
    params_hash_ = cache::hash_params(canonical_);
    log::debug("parameters:\n" + canonical_);
    for (int w = 0; w < jobs; ++w) estimators_.emplace_back(o_.params.ground);
    ground_eval_.ground_classes = semkitti_.ground_raw_ids();
  }

  const std::string& canonical() const { return canonical_; }
  std::uint64_t params_hash() const { return params_hash_; }

  FrameOutcome process(const data::FrameRef& ref, int w) {
    FrameOutcome o;
    auto& est = estimators_[static_cast<std::size_t>(w)];
    if (!o_.params.stateless_ground && sequence_of(ref.id) != last_sequence_[static_cast<std::size_t>(w)]) {
      est.reset();  // a new sequence starts with fresh A-GLE state
      last_sequence_[static_cast<std::size_t>(w)] = sequence_of(ref.id);
    }
    const fs::path cache_file = data::cache_path(o_.out_dir, ref.id, cache::extension_of(cache::CacheKind::cluster));
    auto t0 = std::chrono::steady_clock::now();
    const FileIdentity source = file_identity(ref.points);
    const bool fresh = !o_.force && cache::is_up_to_date(cache_file, source, params_hash_);
    if (fresh && o_.params.stateless_ground && !o_.eval) {
      o.status = FrameStatus::skipped;
      return o;
    }
    data::Frame frame = data::read_frame(ref);
    o.ms["read"] = psa::ms_since(t0);
    if (fresh && !o_.eval) {
      // Stateful ground: the estimator must still see this frame so the next one gets the same state as in
      // an uninterrupted run.
      condition_input(frame.cloud, o_.params);
      est.set_stateless(false);
      est.estimate(frame.cloud);
      o.status = FrameStatus::skipped;
      return o;
    }
    auto result = cluster_frame(frame.cloud, est, o_.params);
    o.ms["ground"] = result.ms_ground;
    o.ms["cluster"] = result.ms_cluster;
    if (!fresh) {
      t0 = std::chrono::steady_clock::now();
      cache::Provenance prov;
      prov.source = source;
      prov.params_hash = params_hash_;
      prov.metadata_json = nlohmann::json{{"tool", "psa-cluster"}, {"frame", ref.id}, {"params", canonical_}}.dump();
      cache::write_cluster_cache(cache_file, result.labels, prov);
      o.ms["write"] = psa::ms_since(t0);
    } else {
      o.status = FrameStatus::skipped;
    }
    o.stats["points"] = frame.cloud.size();
    o.stats["clusters"] = result.clusters;
    o.stats["ground_points"] = result.ground;
    o.stats["noise_points"] = result.noise;
    if (o_.eval && frame.has_labels()) {
      const auto& lab = *frame.labels;
      std::vector<std::uint8_t> est_ground(result.labels.size());
      std::vector<std::uint32_t> raw(result.labels.size());
      for (std::size_t i = 0; i < raw.size(); ++i) {
        est_ground[i] = result.labels[i] == psa::cache::kGroundLabel;
        raw[i] = lab.semantic[i];
      }
      const auto s = score_ground(est_ground, raw, frame.cloud.z, ground_eval_);
      o.stats["ground_f1_strict"] = s.strict.f1();
      o.stats["ground_f1_patchwork"] = s.patchwork.f1();
      if (lab.has_instances) {
        std::vector<std::int32_t> ours, gt;
        for (std::size_t i = 0; i < raw.size(); ++i)
          if (lab.instance[i] > 0 && !semkitti_.is_ground(lab.semantic[i])) {
            ours.push_back(result.labels[i]);
            gt.push_back(lab.instance[i]);
          }
        if (ours.size() >= 2) o.stats["instance_ari"] = adjusted_rand_index(ours, gt);
      }
    }
    return o;
  }

 private:
  ClusterBatchOptions o_;
  std::string canonical_;
  std::uint64_t params_hash_ = 0;
  std::vector<PatchworkPP> estimators_;
  std::vector<std::string> last_sequence_;  // per worker: the sequence its estimator's A-GLE state belongs to
  const data::LearningMap& semkitti_;
  GroundEvalParams ground_eval_;
};

}  // namespace

ClusterBatchResult run_cluster_batch(const std::vector<data::FrameRef>& frames, const ClusterBatchOptions& options, BatchOptions batch) {
  ClusterBatch run(options, batch.jobs);
  batch.sequential_units = !options.params.stateless_ground;
  ClusterBatchResult result;
  result.report = run_batch(frames, batch, [&](const data::FrameRef& ref, int w) { return run.process(ref, w); });
  result.canonical = run.canonical();
  result.params_hash = run.params_hash();
  return result;
}

}  // namespace psa::preprocess
