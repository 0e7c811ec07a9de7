#include "psa/augment/two_view.hpp"

#include <algorithm>
#include <unordered_set>

namespace psa::augment {

TwoViews sample_two_views(const Scene& scene, const ViewPipeline& pipeline, const TwoViewParams& params, Rng& rng) {
  check_scene(scene, "two-view sampler");
  TwoViews views;
  views.query = scene;
  views.key = scene;
  // Every draw below comes from `rng` in a fixed order, so one rng state gives one pair of views.
  if (params.beam_augmentation) {
    views.beam_view = static_cast<int>(rng.below(2));
    auto result = apply_beam_augmentation(scene, params.beam, rng);
    views.beam_sensor = result.sensor;
    (views.beam_view == 0 ? views.query : views.key) = std::move(result.scene);
  }
  Rng query_rng(mix_seed(rng.bits(), 0)), key_rng(mix_seed(rng.bits(), 1));
  pipeline.apply(views.query, query_rng);
  pipeline.apply(views.key, key_rng);

  const auto in_query = present_clusters(views.query), in_key = present_clusters(views.key);
  std::set_intersection(in_query.begin(), in_query.end(), in_key.begin(), in_key.end(),
                        std::back_inserter(views.common_clusters));
  if (params.mask_uncommon_clusters) {
    const std::unordered_set<std::int32_t> common(views.common_clusters.begin(), views.common_clusters.end());
    for (Scene* v : {&views.query, &views.key}) {
      for (auto& id : v->cluster)
        if (id >= 0 && !common.count(id)) id = kNoCluster;
      std::erase_if(v->boxes, [&](const SceneBox& b) { return !common.count(b.cluster); });
    }
  }
  return views;
}

}  // namespace psa::augment
