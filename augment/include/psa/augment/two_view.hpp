#pragma once
// The two-view sampler of the PSA-SSL pretraining loader: both views start as the same scene, the
// beam-pattern augmentation goes to one view chosen at random, then each view runs the view pipeline with its
// own draws; the cluster ids present in both views are what the contrastive and regression losses use.
#include <cstdint>
#include <vector>

#include "psa/augment/beam_augment.hpp"
#include "psa/augment/pipeline.hpp"
#include "psa/augment/scene.hpp"
#include "psa/augment/small_object_sampling.hpp"

namespace psa::augment {

struct TwoViewParams {
  bool beam_augmentation = true;         // apply the beam-pattern augmentation to one of the views
  BeamAugmentParams beam;                // its parameters
  bool mask_uncommon_clusters = true;    // set cluster ids not present in both views to kNoCluster (collate step)
  SmallObjectParams small_objects;       // paste person/cyclist-sized objects first (off by default; needs a database)
};

struct TwoViews {
  Scene query, key;                     // the two augmented views
  int beam_view = -1;                   // 0 = query, 1 = key got the beam augmentation; -1 = neither
  std::string beam_sensor;              // the sensor drawn for it
  std::vector<std::int32_t> common_clusters;  // cluster ids with points in both views, ascending
  std::size_t pasted_objects = 0;       // small objects pasted into the scene before the views were drawn
};

// Deterministic for a given rng state: seed `rng` with frame_seed(seed, frame id) for reproducible views. With
// params.small_objects.enabled and a non-empty `small_objects` database, objects are pasted into the scene first
// (both views share them); otherwise the draws are those of a sampler without the option.
TwoViews sample_two_views(const Scene& scene, const ViewPipeline& pipeline, const TwoViewParams& params, Rng& rng,
                          const SmallObjectDatabase* small_objects = nullptr);

}  // namespace psa::augment
