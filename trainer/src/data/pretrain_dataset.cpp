#include "psa/trainer/data/pretrain_dataset.hpp"

#include <algorithm>
#include <chrono>
#include <system_error>

#include "psa/augment/random.hpp"
#include "psa/augment/two_view.hpp"
#include "psa/augment/view_ops.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/data/dataset.hpp"

namespace psa::trainer {
namespace {

bool has_cluster_point(const augment::Scene& view) {
  return std::any_of(view.cluster.begin(), view.cluster.end(), [](std::int32_t id) { return id >= 0; });
}

// Voxelises one view and labels each voxel row with its representative point's cluster: the reference keeps one
// point per voxel, so the voxel belongs to that point's cluster.
SampleView voxelize_view(augment::Scene&& view, VoxelizeParams params, std::uint64_t seed, bool subtract_min) {
  params.seed = seed;
  SampleView out;
  out.voxels = voxelize(view.cloud, params);
  auto& coords = out.voxels.coordinates;
  if (subtract_min && !coords.empty()) {
    // A per-axis shift keeps the ascending (x, y, z) row order.
    std::int32_t lowest[3] = {coords[0], coords[1], coords[2]};
    for (std::size_t i = 0; i < coords.size(); ++i) lowest[i % 3] = std::min(lowest[i % 3], coords[i]);
    for (std::size_t i = 0; i < coords.size(); ++i) coords[i] -= lowest[i % 3];
  }
  out.voxel_cluster.resize(out.voxels.representative.size());
  for (std::size_t v = 0; v < out.voxel_cluster.size(); ++v)
    out.voxel_cluster[v] = view.cluster[static_cast<std::size_t>(out.voxels.representative[v])];
  out.boxes = std::move(view.boxes);
  return out;
}

}  // namespace

PretrainDataset::PretrainDataset(PretrainDataPaths paths, PretrainDataParams params)
    : paths_(std::move(paths)), params_(std::move(params)) {
  params_.validate();
  two_view_ = params_.resolved_two_view();
  voxelize_ = params_.voxelize_params();
  pipeline_ = params_.pipeline_yaml.empty() ? augment::ViewPipeline::reference()
                                            : augment::ViewPipeline::from_file(params_.pipeline_yaml);
  psa::data::DiscoveryParams discovery;
  discovery.format = psa::data::parse_frame_format(params_.format);
  auto discovered = psa::data::discover_frames(paths_.dataset, discovery);

  // Existence only: a stat per cache keeps opening a 20k-frame dataset under a second; freshness needs the frame's
  // hash and is checked when the frame is loaded.
  std::vector<std::string> missing;
  for (auto& ref : discovered) {
    const auto caches = frame_cache_paths(ref, paths_.clusters, paths_.boxes);
    std::string reason;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(caches.clusters, ec))
      reason = caches.clusters.string() + " (frame " + ref.id + "): no cluster cache for this frame (run psa-cluster)";
    else if (!std::filesystem::is_regular_file(caches.boxes, ec))
      reason = caches.boxes.string() + " (frame " + ref.id + "): no box cache for this frame (run psa-fitboxes)";
    if (reason.empty()) {
      frames_.push_back(std::move(ref));
    } else if (params_.skip_bad) {
      skipped_at_open_.push_back(std::move(reason));
    } else {
      missing.push_back(std::move(reason));
    }
  }
  if (!missing.empty())
    throw Error(missing.front() + (missing.size() > 1 ? " (and " + std::to_string(missing.size() - 1) +
                                                            " more frames lack caches; data.skip_bad skips them)"
                                                      : ""),
                {paths_.dataset.string(), ""});
  if (!skipped_at_open_.empty())
    log::warn("pretraining data: skipped " + std::to_string(skipped_at_open_.size()) + " of " +
              std::to_string(discovered.size()) + " frames without caches, first: " + skipped_at_open_.front());
  if (frames_.empty())
    throw Error("no usable frames: " + std::to_string(discovered.size()) + " discovered, " +
                    std::to_string(skipped_at_open_.size()) + " without caches" +
                    (skipped_at_open_.empty() ? "" : " (first: " + skipped_at_open_.front() + ")"),
                {paths_.dataset.string(), ""});
  if (two_view_.small_objects.enabled) build_small_object_database();
}

// Objects of person or cyclist size from up to database_frames training frames, evenly spread over the set: only
// training frames, and the same database for every rank and worker.
void PretrainDataset::build_small_object_database() {
  const auto wanted = static_cast<std::size_t>(two_view_.small_objects.database_frames);
  const std::size_t n = frames_.size(), take = std::min(n, wanted);
  for (std::size_t k = 0; k < take; ++k) {
    const auto index = static_cast<std::int64_t>(k * n / take);
    try {
      small_objects_.add(read_scene(index).scene, two_view_.small_objects);
    } catch (const UsageError&) {
      throw;
    } catch (const Error& e) {
      if (!params_.skip_bad) throw e.with_context({frames_[static_cast<std::size_t>(index)].points.string(), frames_[static_cast<std::size_t>(index)].id});
      log::warn("small-object database: skipping bad frame: " + std::string(e.what()));
    }
  }
  log::info("small-object database: " + std::to_string(small_objects_.size()) + " objects from " + std::to_string(take) + " frames");
}

const psa::data::FrameRef& PretrainDataset::frame(std::int64_t index) const {
  if (index < 0 || index >= size())
    throw UsageError("frame index " + std::to_string(index) + " outside the dataset's " + std::to_string(size()) +
                     " frames");
  return frames_[static_cast<std::size_t>(index)];
}

std::uint64_t PretrainDataset::draw_seed(std::int64_t epoch, std::int64_t index) const {
  return augment::mix_seed(augment::mix_seed(params_.seed, static_cast<std::uint64_t>(epoch)),
                           static_cast<std::uint64_t>(index));
}

FrameScene PretrainDataset::read_scene(std::int64_t index) const {
  const auto& ref = frame(index);
  FrameSceneParams p;
  p.use_rejected_clusters = params_.use_rejected_clusters;
  p.check_freshness = params_.check_freshness;
  return read_frame_scene(ref, frame_cache_paths(ref, paths_.clusters, paths_.boxes), p);
}

PretrainSample PretrainDataset::load(std::int64_t index, std::uint64_t draw_seed) const {
  frame(index);  // range check
  const auto t0 = std::chrono::steady_clock::now();
  PretrainSample sample;
  sample.requested_index = index;
  const auto n = static_cast<std::uint64_t>(size());
  std::string last_problem;
  ErrorContext last_context{frames_[static_cast<std::size_t>(index)].points.string(),
                            frames_[static_cast<std::size_t>(index)].id};
  for (int attempt = 0; attempt <= params_.max_retries; ++attempt) {
    // Each attempt has its own stream, so a replacement does not shift the draws of the attempts before it.
    augment::Rng rng(augment::mix_seed(draw_seed, static_cast<std::uint64_t>(attempt)));
    std::int64_t current = index;
    if (attempt > 0 && n > 1) {
      // "a random other sample" (reference): uniform over the frames except the one asked for.
      const auto pick = static_cast<std::int64_t>(rng.below(n - 1));
      current = pick >= index ? pick + 1 : pick;
    }
    const auto& ref = frames_[static_cast<std::size_t>(current)];
    last_context = {ref.points.string(), ref.id};
    augment::TwoViews views;
    try {
      FrameScene scene = read_scene(current);
      views = augment::sample_two_views(scene.scene, pipeline_, two_view_, rng, &small_objects_);
    } catch (const UsageError&) {
      throw;  // a parameter problem, not the frame's
    } catch (const Error& e) {
      if (!params_.skip_bad) throw e.with_context(last_context);
      ++sample.skipped_bad;
      skipped_at_load_.fetch_add(1);
      last_problem = e.what();
      log::warn("pretraining data: skipping bad frame: " + last_problem);
      continue;
    }
    augment::drop_sparse_boxes(views.query, static_cast<std::size_t>(params_.min_box_points));
    augment::drop_sparse_boxes(views.key, static_cast<std::size_t>(params_.min_box_points));
    if (!has_cluster_point(views.query) || !has_cluster_point(views.key)) {
      ++sample.replacements;
      last_problem = "frame " + ref.id + ": a view has no cluster point after augmentation";
      continue;
    }
    const std::uint64_t query_seed = rng.bits(), key_seed = rng.bits();
    sample.index = current;
    sample.frame_id = ref.id;
    sample.beam_view = views.beam_view;
    sample.beam_sensor = views.beam_sensor;
    try {
      sample.query = voxelize_view(std::move(views.query), voxelize_, query_seed, params_.subtract_min_coordinate);
      sample.key = voxelize_view(std::move(views.key), voxelize_, key_seed, params_.subtract_min_coordinate);
    } catch (const UsageError&) {
      throw;
    } catch (const Error& e) {
      throw e.with_context(last_context);
    }
    sample.load_ms = ms_since(t0);
    return sample;
  }
  throw Error("no usable sample for dataset index " + std::to_string(index) + " after " +
                  std::to_string(params_.max_retries + 1) + " attempts (" + std::to_string(sample.replacements) +
                  " without cluster points, " + std::to_string(sample.skipped_bad) + " bad frames); last: " +
                  last_problem,
              last_context);
}

}  // namespace psa::trainer
