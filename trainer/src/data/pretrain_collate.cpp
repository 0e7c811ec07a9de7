#include "psa/trainer/data/pretrain_collate.hpp"

#include <algorithm>
#include <limits>
#include <unordered_map>

#include "psa/common/error.hpp"

namespace psa::trainer {
namespace {

// Cluster ids of a view's voxels, ascending and unique.
std::vector<std::int32_t> voxel_clusters_present(const SampleView& view) {
  std::vector<std::int32_t> ids;
  for (const auto id : view.voxel_cluster)
    if (id >= 0) ids.push_back(id);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

void append_box(std::vector<float>& out, const Box3D& b) {
  out.insert(out.end(), {static_cast<float>(b.cx), static_cast<float>(b.cy), static_cast<float>(b.cz),
                         static_cast<float>(b.l), static_cast<float>(b.w), static_cast<float>(b.h),
                         static_cast<float>(b.yaw)});
}

void check_view(const SampleView& view, const PretrainSample& s, const char* name) {
  const auto voxels = static_cast<std::size_t>(view.voxels.voxels());
  if (view.voxel_cluster.size() != voxels || view.voxels.coordinates.size() != 3 * voxels ||
      view.voxels.features.size() != Voxelization::kFeatureCount * voxels)
    throw Error(std::string("collate: ") + name + " view has " + std::to_string(voxels) + " voxels but " +
                    std::to_string(view.voxel_cluster.size()) + " voxel cluster ids, " +
                    std::to_string(view.voxels.coordinates.size()) + " coordinates and " +
                    std::to_string(view.voxels.features.size()) + " features",
                {"", s.frame_id});
}

}  // namespace

PretrainBatch collate(std::vector<PretrainSample>&& samples) {
  PretrainBatch batch;
  std::size_t query_voxels = 0, key_voxels = 0;
  for (const auto& s : samples) {
    check_view(s.query, s, "query");
    check_view(s.key, s, "key");
    query_voxels += s.query.voxel_cluster.size();
    key_voxels += s.key.voxel_cluster.size();
  }
  batch.query.voxel_segment.reserve(query_voxels);
  batch.query.voxel_cluster.reserve(query_voxels);
  batch.query.voxel_box.reserve(query_voxels * kBoxValues);
  batch.key.voxel_segment.reserve(key_voxels);
  batch.key.voxel_cluster.reserve(key_voxels);
  batch.key.voxel_box.reserve(key_voxels * kBoxValues);
  batch.query.voxel_offset.push_back(0);
  batch.key.voxel_offset.push_back(0);
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

  for (std::size_t scene = 0; scene < samples.size(); ++scene) {
    PretrainSample& s = samples[scene];
    // A cluster counts as present in a view only if it owns a voxel there and the view still has its box.
    std::unordered_map<std::int32_t, const Box3D*> query_box, key_box;
    for (const auto& b : s.query.boxes) query_box[b.cluster] = &b.box;
    for (const auto& b : s.key.boxes) key_box[b.cluster] = &b.box;
    const auto in_query = voxel_clusters_present(s.query), in_key = voxel_clusters_present(s.key);
    std::vector<std::int32_t> common;
    std::set_intersection(in_query.begin(), in_query.end(), in_key.begin(), in_key.end(), std::back_inserter(common));
    std::erase_if(common, [&](std::int32_t id) { return !query_box.count(id) || !key_box.count(id); });

    std::unordered_map<std::int32_t, std::int64_t> segment_of;
    for (const auto id : common) {
      segment_of[id] = batch.segment_count++;
      batch.segment_scene.push_back(static_cast<std::int64_t>(scene));
      batch.segment_cluster.push_back(id);
      append_box(batch.query.segment_box, *query_box.at(id));
      append_box(batch.key.segment_box, *key_box.at(id));
    }
    const auto fill = [&](SampleView& view, PretrainView& out,
                          const std::unordered_map<std::int32_t, const Box3D*>& boxes) {
      for (const auto id : view.voxel_cluster) {
        const auto it = id >= 0 ? segment_of.find(id) : segment_of.end();
        out.voxel_cluster.push_back(id);
        if (it == segment_of.end()) {
          out.voxel_segment.push_back(-1);
          out.voxel_box.insert(out.voxel_box.end(), kBoxValues, kNaN);
        } else {
          out.voxel_segment.push_back(it->second);
          append_box(out.voxel_box, *boxes.at(id));
        }
      }
      out.voxel_offset.push_back(out.voxel_offset.back() + view.voxels.voxels());
      out.scenes.push_back(std::move(view.voxels));
    };
    fill(s.query, batch.query, query_box);
    fill(s.key, batch.key, key_box);
    batch.sample_index.push_back(s.index);
    batch.frame_id.push_back(std::move(s.frame_id));
    batch.load_ms += s.load_ms;
    batch.replacements += s.replacements;
    batch.skipped_bad += s.skipped_bad;
  }
  return batch;
}

}  // namespace psa::trainer
