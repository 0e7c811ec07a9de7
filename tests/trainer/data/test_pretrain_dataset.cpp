#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>

#include "pretrain_test_data.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/data/pretrain_dataset.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;

namespace psa::trainer {
namespace {

using test_data::TinyCluster;
using test_data::TinyFrame;

std::set<std::int32_t> clusters_of(const SampleView& v) {
  std::set<std::int32_t> ids;
  for (const auto id : v.voxel_cluster)
    if (id >= 0) ids.insert(id);
  return ids;
}

std::set<std::int32_t> box_clusters(const SampleView& v) {
  std::set<std::int32_t> ids;
  for (const auto& b : v.boxes) ids.insert(b.cluster);
  return ids;
}

// Expects `f` to throw psa::Error whose text holds every needle.
template <typename F>
void expect_error(F&& f, const std::vector<std::string>& needles) {
  try {
    f();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    for (const auto& n : needles) EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what() << "\nmissing: " << n;
  }
}

class PretrainDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override { pipeline_ = test_data::write_pipeline(tmp_ / "empty.yaml", "[]"); }
  PretrainDataParams plain() const { return test_data::plain_params(pipeline_); }
  test::TempDir tmp_;
  fs::path pipeline_;
};

TEST_F(PretrainDatasetTest, OpensAndListsFramesWithBothCaches) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {TinyCluster{}}}, {"b", {TinyCluster{}}}, {"c", {TinyCluster{}}}});
  PretrainDataset dataset(ds.paths, plain());
  ASSERT_EQ(dataset.size(), 3);
  EXPECT_EQ(dataset.frame(0).id, "a");
  EXPECT_EQ(dataset.frame(2).id, "c");
  EXPECT_TRUE(dataset.skipped_at_open().empty());
  EXPECT_THROW(dataset.frame(3), UsageError);
  EXPECT_THROW(dataset.load(-1, 0), UsageError);
}

TEST_F(PretrainDatasetTest, MissingCacheNamesFrameAndFile) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {TinyCluster{}}}, {"b", {TinyCluster{}}}, {"c", {TinyCluster{}}}});
  fs::remove(ds.paths.clusters / "b.clu");
  fs::remove(ds.paths.boxes / "c.box");
  expect_error([&] { PretrainDataset d(ds.paths, plain()); },
               {"b.clu", "frame b", "no cluster cache", "psa-cluster", "1 more"});

  auto p = plain();
  p.skip_bad = true;
  PretrainDataset skipping(ds.paths, p);
  ASSERT_EQ(skipping.size(), 1);
  EXPECT_EQ(skipping.frame(0).id, "a");
  ASSERT_EQ(skipping.skipped_at_open().size(), 2u);
  EXPECT_NE(skipping.skipped_at_open()[1].find("c.box"), std::string::npos) << skipping.skipped_at_open()[1];
}

TEST_F(PretrainDatasetTest, EmptyDatasetIsAClearError) {
  // A frame list without entries, and a dataset whose every frame lacks caches.
  write_file_atomic(tmp_ / "empty.txt", "# no frames\n");
  expect_error([&] { PretrainDataset d({tmp_ / "empty.txt", tmp_ / "c", tmp_ / "b"}, plain()); }, {"no usable frames"});
  const auto ds = test_data::write_tiny_dataset(tmp_ / "d", {{"a", {TinyCluster{}}}});
  fs::remove(ds.paths.boxes / "a.box");
  auto p = plain();
  p.skip_bad = true;
  expect_error([&] { PretrainDataset d(ds.paths, p); }, {"no usable frames", "1 without caches", "a.box"});
  expect_error([&] { PretrainDataset d({tmp_ / "nowhere", tmp_ / "c", tmp_ / "b"}, plain()); }, {"nowhere"});
}

TEST_F(PretrainDatasetTest, StaleClusterCacheNamesFrame) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {TinyCluster{}}}, {"b", {TinyCluster{}}}});
  // Same size, one byte different: only the content hash can tell.
  auto bytes = test::read_bytes(ds.frame_files[0]);
  bytes[bytes.size() - 1] ^= 0x01;
  write_file_atomic(ds.frame_files[0], bytes);
  PretrainDataset dataset(ds.paths, plain());
  expect_error([&] { dataset.load(0, 7); }, {"stale", "frame a", "a.clu"});
  EXPECT_NO_THROW(dataset.load(1, 7));

  auto p = plain();
  p.check_freshness = false;
  PretrainDataset unchecked(ds.paths, p);
  EXPECT_NO_THROW(unchecked.load(0, 7));

  p = plain();
  p.skip_bad = true;
  PretrainDataset skipping(ds.paths, p);
  const auto s = skipping.load(0, 7);
  EXPECT_EQ(s.requested_index, 0);
  EXPECT_EQ(s.index, 1);
  EXPECT_EQ(s.frame_id, "b");
  EXPECT_EQ(s.skipped_bad, 1);
  EXPECT_EQ(skipping.skipped_at_load(), 1);
}

TEST_F(PretrainDatasetTest, BoxCacheOfAnotherClusteringIsStale) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {TinyCluster{}}}});
  // Re-cluster the frame (same labels, other parameters): the box cache's dependency no longer matches.
  const auto clusters = cache::read_cluster_cache(ds.paths.clusters / "a.clu");
  cache::Provenance prov = clusters.header.provenance;
  prov.params_hash += 1;
  cache::write_cluster_cache(ds.paths.clusters / "a.clu", clusters.labels, prov);
  PretrainDataset dataset(ds.paths, plain());
  expect_error([&] { dataset.load(0, 1); }, {"stale", "another cluster cache", "a.box", "frame a"});
}

TEST_F(PretrainDatasetTest, PointCountMismatchAndCorruptCacheNameTheFile) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {TinyCluster{}}}, {"b", {TinyCluster{}}}});
  // A frame grown by one point: the caches describe the old one.
  auto bytes = test::read_bytes(ds.frame_files[0]);
  bytes += std::string(16, '\0');
  write_file_atomic(ds.frame_files[0], bytes);
  // A truncated box cache.
  auto box = test::read_bytes(ds.paths.boxes / "b.box");
  write_file_atomic(ds.paths.boxes / "b.box", box.substr(0, box.size() / 2));
  auto p = plain();
  p.check_freshness = false;  // the point-count check must catch it on its own
  PretrainDataset dataset(ds.paths, p);
  expect_error([&] { dataset.load(0, 1); }, {"point count", "frame a"});
  expect_error([&] { dataset.load(1, 1); }, {"b.box", "frame b"});
}

TEST_F(PretrainDatasetTest, FewPointBoxesAreMaskedAfterAugmentation) {
  // Cluster 0: 200 points, cluster 1: exactly 20 (<= 20 is dropped), cluster 2: 21 (kept).
  const auto ds = test_data::write_tiny_dataset(
      tmp_.path(), {{"a", {{10, 0, 200}, {-10, 0, 20}, {0, 10, 21}}}});
  PretrainDataset dataset(ds.paths, plain());
  const auto s = dataset.load(0, 3);
  EXPECT_EQ(clusters_of(s.query), (std::set<std::int32_t>{0, 2}));
  EXPECT_EQ(clusters_of(s.key), (std::set<std::int32_t>{0, 2}));
  EXPECT_EQ(box_clusters(s.query), (std::set<std::int32_t>{0, 2}));
  // With a threshold of 19 the 20-point cluster stays.
  auto p = plain();
  p.min_box_points = 19;
  PretrainDataset lenient(ds.paths, p);
  EXPECT_EQ(clusters_of(lenient.load(0, 3).query), (std::set<std::int32_t>{0, 1, 2}));
}

TEST_F(PretrainDatasetTest, RejectedClustersHaveNoIdUnlessAsked) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {{10, 0, 200}, {-10, 0, 200, false}}}});
  PretrainDataset dataset(ds.paths, plain());
  EXPECT_EQ(clusters_of(dataset.load(0, 1).query), (std::set<std::int32_t>{0}));
  auto p = plain();
  p.use_rejected_clusters = true;
  PretrainDataset keeping(ds.paths, p);
  EXPECT_EQ(clusters_of(keeping.load(0, 1).query), (std::set<std::int32_t>{0, 1}));
}

TEST_F(PretrainDatasetTest, ViewWithoutClustersIsReplacedDeterministically) {
  // "empty" has only a rejected cluster and ground; the others have clusters.
  const auto ds = test_data::write_tiny_dataset(
      tmp_.path(), {{"b1", {TinyCluster{}}}, {"b2", {TinyCluster{}}}, {"empty", {{10, 0, 200, false}}}, {"b3", {TinyCluster{}}}});
  PretrainDataset dataset(ds.paths, plain());
  ASSERT_EQ(dataset.frame(3).id, "empty");  // frames sort by id
  const auto s = dataset.load(3, 99);
  EXPECT_EQ(s.requested_index, 3);
  EXPECT_NE(s.index, 3);
  EXPECT_NE(s.frame_id, "empty");
  EXPECT_GE(s.replacements, 1);
  EXPECT_FALSE(clusters_of(s.query).empty());
  // The replacement depends on the seed only.
  EXPECT_EQ(dataset.load(3, 99).index, s.index);
  // A frame with clusters is not replaced.
  EXPECT_EQ(dataset.load(1, 99).replacements, 0);

  // Nothing but clusterless frames: fails after max_retries + 1 attempts, naming the problem.
  const auto bare = test_data::write_tiny_dataset(tmp_ / "bare", {{"x", {{10, 0, 200, false}}}, {"y", {}}});
  auto p = plain();
  p.max_retries = 3;
  PretrainDataset hopeless(bare.paths, p);
  expect_error([&] { hopeless.load(0, 1); }, {"after 4 attempts", "no cluster point"});
}

TEST_F(PretrainDatasetTest, LoadDependsOnlyOnIndexAndSeed) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {{10, 0, 300}, {-8, 3, 300}}}});
  auto p = plain();
  p.pipeline_yaml.clear();  // the reference pipeline, with all its random draws
  p.lidar_aug = "single";
  p.max_voxels = 400;
  PretrainDataset dataset(ds.paths, p);
  const auto a = dataset.load(0, 5), b = dataset.load(0, 5), c = dataset.load(0, 6);
  EXPECT_EQ(a.query.voxels.coordinates, b.query.voxels.coordinates);
  EXPECT_EQ(a.key.voxels.features, b.key.voxels.features);
  EXPECT_EQ(a.key.voxel_cluster, b.key.voxel_cluster);
  EXPECT_NE(a.query.voxels.features, c.query.voxels.features);
  EXPECT_LE(a.query.voxels.voxels(), 400);
  EXPECT_NE(dataset.draw_seed(0, 0), dataset.draw_seed(1, 0));
  EXPECT_NE(dataset.draw_seed(0, 0), dataset.draw_seed(0, 1));
}

TEST_F(PretrainDatasetTest, VoxelRowsCarryTheirRepresentativesCluster) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {{10, 0, 300}, {-8, 3, 300}}}});
  PretrainDataset dataset(ds.paths, plain());
  const auto s = dataset.load(0, 2);
  const auto scene = dataset.read_scene(0).scene;  // the empty pipeline leaves the points as they are
  ASSERT_EQ(s.query.voxels.representative.size(), s.query.voxel_cluster.size());
  for (std::size_t v = 0; v < s.query.voxel_cluster.size(); ++v)
    EXPECT_EQ(s.query.voxel_cluster[v], scene.cluster[static_cast<std::size_t>(s.query.voxels.representative[v])]);
  // subtract_min_coordinate: every axis starts at 0.
  std::int32_t lowest[3] = {1 << 30, 1 << 30, 1 << 30};
  for (std::size_t i = 0; i < s.query.voxels.coordinates.size(); ++i)
    lowest[i % 3] = std::min(lowest[i % 3], s.query.voxels.coordinates[i]);
  EXPECT_EQ(lowest[0], 0);
  EXPECT_EQ(lowest[1], 0);
  EXPECT_EQ(lowest[2], 0);
}

TEST_F(PretrainDatasetTest, NonFinitePointsAreDroppedBeforeAugmentation) {
  const auto ds = test_data::write_tiny_dataset(tmp_.path(), {{"a", {TinyCluster{}}}});
  // Turn the first ground point into NaN and rewrite the caches for the new file.
  auto bytes = test::read_bytes(ds.frame_files[0]);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(bytes.data(), &nan, 4);
  write_file_atomic(ds.frame_files[0], bytes);
  const auto labels = cache::read_cluster_cache(ds.paths.clusters / "a.clu").labels;
  test_data::write_caches(ds.frame_files[0], labels, ds.paths.clusters / "a.clu", ds.paths.boxes / "a.box");
  PretrainDataset dataset(ds.paths, plain());
  const auto scene = dataset.read_scene(0);
  EXPECT_EQ(scene.scene.size(), labels.size() - 1);
  EXPECT_EQ(scene.source_point.front(), 1u);
  EXPECT_NO_THROW(dataset.load(0, 1));
}

}  // namespace
}  // namespace psa::trainer
