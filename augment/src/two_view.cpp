#include "psa/augment/two_view.hpp"

#include <algorithm>
#include <unordered_set>

namespace psa::augment {

TwoViews sample_two_views(const Scene& original, const ViewPipeline& pipeline, const TwoViewParams& params, Rng& rng,
                          const SmallObjectDatabase* small_objects) {
  check_scene(original, "two-view sampler");
  TwoViews views;
  // Every draw below comes from `rng` in a fixed order, so one rng state gives one pair of views.
  Scene pasted;
  const bool paste = params.small_objects.enabled && small_objects && !small_objects->empty();
  if (paste) {
    pasted = original;
    Rng paste_rng(mix_seed(rng.bits(), 2));
    views.pasted_objects = paste_small_objects(pasted, *small_objects, params.small_objects, paste_rng);
  }
  const Scene& scene = paste ? pasted : original;
  views.query = scene;
  views.key = scene;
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
