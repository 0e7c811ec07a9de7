#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "pretrain_test_data.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/data/pretrain_collate.hpp"
#include "test_support.hpp"

namespace psa::trainer {
namespace {

// A view whose voxel rows carry the given cluster ids (one voxel per id, at x = row), with boxes for `boxed`.
SampleView view_of(const std::vector<std::int32_t>& voxel_clusters, const std::vector<std::int32_t>& boxed,
                   double box_offset) {
  SampleView v;
  for (std::size_t r = 0; r < voxel_clusters.size(); ++r) {
    v.voxels.coordinates.insert(v.voxels.coordinates.end(), {static_cast<std::int32_t>(r), 0, 0});
    v.voxels.features.insert(v.voxels.features.end(), {static_cast<float>(r), 0, 0, 0.5f});
    v.voxels.representative.push_back(static_cast<std::int64_t>(r));
    v.voxel_cluster.push_back(voxel_clusters[r]);
  }
  for (const auto id : boxed) {
    augment::SceneBox b;
    b.cluster = id;
    b.box = {id + box_offset, 2.0 * id, -1, 4, 2, 1.5, 0.25 * id};
    v.boxes.push_back(b);
  }
  return v;
}

PretrainSample sample_of(SampleView q, SampleView k, std::int64_t index, const std::string& id) {
  PretrainSample s;
  s.requested_index = s.index = index;
  s.frame_id = id;
  s.query = std::move(q);
  s.key = std::move(k);
  s.load_ms = 1.5;
  s.replacements = 1;
  return s;
}

TEST(PretrainCollate, CommonClustersBecomeBatchWideSegments) {
  std::vector<PretrainSample> samples;
  // Scene 0: query voxels of clusters 3, 1, -1, 5, 1; key voxels of 5, 7, 1. Common: 1 and 5. Cluster 7 has no
  // query voxel; cluster 3 no key voxel.
  samples.push_back(sample_of(view_of({3, 1, -1, 5, 1}, {1, 3, 5}, 0.0), view_of({5, 7, 1}, {1, 5, 7}, 0.5), 4, "f4"));
  // Scene 1: cluster 2 in both; cluster 9 has voxels in both views but no box in the key view, so it is not common.
  samples.push_back(sample_of(view_of({2, 9}, {2, 9}, 0.0), view_of({9, 2, 2}, {2}, 0.5), 7, "f7"));
  // Scene 2: nothing in common.
  samples.push_back(sample_of(view_of({0}, {0}, 0.0), view_of({-1}, {}, 0.5), 1, "f1"));
  const auto batch = collate(std::move(samples));

  ASSERT_EQ(batch.scenes(), 3);
  EXPECT_EQ(batch.segment_count, 3);
  EXPECT_EQ(batch.segment_scene, (std::vector<std::int64_t>{0, 0, 1}));
  EXPECT_EQ(batch.segment_cluster, (std::vector<std::int32_t>{1, 5, 2}));
  EXPECT_EQ(batch.sample_index, (std::vector<std::int64_t>{4, 7, 1}));
  EXPECT_EQ(batch.frame_id, (std::vector<std::string>{"f4", "f7", "f1"}));
  EXPECT_EQ(batch.query.voxel_segment, (std::vector<std::int64_t>{-1, 0, -1, 1, 0, 2, -1, -1}));
  EXPECT_EQ(batch.key.voxel_segment, (std::vector<std::int64_t>{1, -1, 0, -1, 2, 2, -1}));
  EXPECT_EQ(batch.query.voxel_cluster, (std::vector<std::int32_t>{3, 1, -1, 5, 1, 2, 9, 0}));
  EXPECT_EQ(batch.query.voxel_offset, (std::vector<std::int64_t>{0, 5, 7, 8}));
  EXPECT_EQ(batch.key.voxel_offset, (std::vector<std::int64_t>{0, 3, 6, 7}));
  EXPECT_DOUBLE_EQ(batch.load_ms, 4.5);
  EXPECT_EQ(batch.replacements, 3);

  // Per-voxel boxes: the cluster's box in that view, NaN elsewhere.
  ASSERT_EQ(batch.query.voxel_box.size(), 8u * kBoxValues);
  EXPECT_TRUE(std::isnan(batch.query.voxel_box[0]));
  EXPECT_FLOAT_EQ(batch.query.voxel_box[1 * kBoxValues + 0], 1.0f);  // cluster 1, query offset 0
  EXPECT_FLOAT_EQ(batch.query.voxel_box[1 * kBoxValues + 6], 0.25f);
  EXPECT_FLOAT_EQ(batch.key.voxel_box[0 * kBoxValues + 0], 5.5f);    // cluster 5, key offset 0.5
  EXPECT_TRUE(std::isnan(batch.key.voxel_box[1 * kBoxValues + 3]));
  // Per-segment boxes in each view.
  ASSERT_EQ(batch.query.segment_box.size(), 3u * kBoxValues);
  EXPECT_FLOAT_EQ(batch.query.segment_box[1 * kBoxValues + 0], 5.0f);
  EXPECT_FLOAT_EQ(batch.key.segment_box[1 * kBoxValues + 0], 5.5f);
  EXPECT_FLOAT_EQ(batch.key.segment_box[2 * kBoxValues + 1], 4.0f);
  // Voxelisations move over in scene order.
  ASSERT_EQ(batch.query.scenes.size(), 3u);
  EXPECT_EQ(batch.query.scenes[0].voxels(), 5);
  EXPECT_EQ(batch.key.scenes[1].voxels(), 3);
}

TEST(PretrainCollate, EmptyInputGivesEmptyBatch) {
  const auto batch = collate({});
  EXPECT_EQ(batch.scenes(), 0);
  EXPECT_EQ(batch.segment_count, 0);
  EXPECT_EQ(batch.query.voxel_offset, (std::vector<std::int64_t>{0}));
}

TEST(PretrainCollate, MismatchedPerVoxelArraysNameTheFrame) {
  std::vector<PretrainSample> samples;
  auto q = view_of({1, 2}, {1, 2}, 0);
  q.voxel_cluster.pop_back();
  samples.push_back(sample_of(std::move(q), view_of({1}, {1}, 0), 0, "broken/000003"));
  try {
    collate(std::move(samples));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("broken/000003"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("2 voxels but 1"), std::string::npos) << e.what();
  }
}

// On real loads: segments are exactly the clusters with voxels in both views after the voxel cap, and the batch's
// per-voxel rows line up with each scene's Voxelization rows.
TEST(PretrainCollate, SegmentsFollowTheVoxelCapOnRealLoads) {
  test::TempDir tmp;
  const auto pipeline = test_data::write_pipeline(tmp / "p.yaml", "[{op: world_rotation}, {op: drop_cuboids}]");
  std::vector<test_data::TinyFrame> frames;
  for (int f = 0; f < 2; ++f) {
    test_data::TinyFrame fr{std::string(1, 'f').append(std::to_string(f)), {}, 1000};
    for (int c = 0; c < 8; ++c) fr.clusters.push_back({static_cast<float>(5 + 3 * c), static_cast<float>(c - 4), 8});
    frames.push_back(fr);
  }
  const auto ds = test_data::write_tiny_dataset(tmp.path(), frames);
  auto p = test_data::plain_params(pipeline);
  p.max_voxels = 60;  // of ~1060 occupied voxels: most 8-voxel clusters lose every voxel in some view
  p.min_box_points = 3;
  PretrainDataset dataset(ds.paths, p);
  std::vector<PretrainSample> samples{dataset.load(0, 11), dataset.load(1, 12)};
  const auto copy = samples;
  const auto batch = collate(std::move(samples));
  std::size_t segment = 0;
  for (std::size_t s = 0; s < copy.size(); ++s) {
    std::set<std::int32_t> q, k, common;
    for (const auto id : copy[s].query.voxel_cluster) if (id >= 0) q.insert(id);
    for (const auto id : copy[s].key.voxel_cluster) if (id >= 0) k.insert(id);
    for (const auto id : q) if (k.count(id)) common.insert(id);
    EXPECT_LT(common.size(), 8u) << "the cap should have removed some cluster";
    for (const auto id : common) {
      ASSERT_LT(segment, batch.segment_cluster.size());
      EXPECT_EQ(batch.segment_cluster[segment], id);
      EXPECT_EQ(batch.segment_scene[segment], static_cast<std::int64_t>(s));
      ++segment;
    }
    const auto offset = static_cast<std::size_t>(batch.query.voxel_offset[s]);
    const auto& rows = copy[s].query.voxel_cluster;
    EXPECT_EQ(batch.query.scenes[s].coordinates, copy[s].query.voxels.coordinates);
    for (std::size_t r = 0; r < rows.size(); ++r) {
      EXPECT_EQ(batch.query.voxel_cluster[offset + r], rows[r]);
      const bool in_common = rows[r] >= 0 && common.count(rows[r]);
      EXPECT_EQ(batch.query.voxel_segment[offset + r] >= 0, in_common) << "scene " << s << " row " << r;
    }
  }
  EXPECT_EQ(segment, static_cast<std::size_t>(batch.segment_count));
  EXPECT_GT(batch.segment_count, 0) << "pick seeds that leave some cluster in both views";
}

}  // namespace
}  // namespace psa::trainer
