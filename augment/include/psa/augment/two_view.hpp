#pragma once
// The two-view sampler of the PSA-SSL pretraining loader: both views start as the same scene, the
// beam-pattern augmentation goes to one view chosen at random, then each view runs the view pipeline with its
// own draws; the cluster ids present in both views are what the contrastive and regression losses use.
#include <cstdint>
#include <vector>

#include "psa/augment/beam_augment.hpp"
#include "psa/augment/pipeline.hpp"
#include "psa/augment/scene.hpp"

namespace psa::augment {

struct TwoViewParams {
  bool beam_augmentation = true;         // apply the beam-pattern augmentation to one of the views
  BeamAugmentParams beam;                // its parameters
  bool mask_uncommon_clusters = true;    // set cluster ids not present in both views to kNoCluster (collate step)
};

struct TwoViews {
  Scene query, key;                     // the two augmented views
  int beam_view = -1;                   // 0 = query, 1 = key got the beam augmentation; -1 = neither
  std::string beam_sensor;              // the sensor drawn for it
  std::vector<std::int32_t> common_clusters;  // cluster ids with points in both views, ascending
};

// Deterministic for a given rng state: seed `rng` with frame_seed(seed, frame id) for reproducible views.
TwoViews sample_two_views(const Scene& scene, const ViewPipeline& pipeline, const TwoViewParams& params, Rng& rng);

}  // namespace psa::augment
