// The box stage on the real frames, with the reference HDBSCAN clusters of ../shared/reference/oracle: the
// fast L-shape search agrees with the exhaustive one on every cluster, and the boxes of the real KITTI frame
// match its annotated cars.
#include <gtest/gtest.h>

#include <cstring>
#include <map>

#include "psa/common/atomic_file.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/frame.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"
#include "psa/preprocess/boxes/lshape_fit.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using namespace psa::preprocess;

namespace {

std::optional<std::vector<std::int32_t>> oracle_labels(const std::string& frame) {
  const auto shared = psa::test::shared_dir();
  if (!shared) return std::nullopt;
  const fs::path p = *shared / "reference/oracle" / (frame + ".hdbscan_eps0.25.i32");
  if (!fs::exists(p)) return std::nullopt;
  const std::string b = psa::read_file(p);
  std::vector<std::int32_t> v(b.size() / 4);
  std::memcpy(v.data(), b.data(), v.size() * 4);
  return v;
}

struct Clusters {
  std::map<std::int32_t, std::pair<std::vector<float>, std::vector<float>>> xy;
};

Clusters clusters_of(const psa::PointCloud& cloud, const std::vector<std::int32_t>& labels) {
  Clusters c;
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] >= 0) {
      c.xy[labels[i]].first.push_back(cloud.x[i]);
      c.xy[labels[i]].second.push_back(cloud.y[i]);
    }
  return c;
}

void expect_fast_equals_exhaustive(const std::string& file, const std::string& stem,
                                   std::initializer_list<LShapeCriterion> criteria) {
  PSA_REQUIRE_REAL_FRAME(path, file);
  const auto labels = oracle_labels(stem);
  if (!labels) GTEST_SKIP() << "oracle clusters for " << stem << " not found";
  psa::data::FrameRef ref;
  ref.points = path;
  const auto frame = psa::data::read_frame(ref);
  ASSERT_EQ(labels->size(), frame.cloud.size());
  const Clusters c = clusters_of(frame.cloud, *labels);
  ASSERT_GT(c.xy.size(), 30u);
  for (auto criterion : criteria) {
    LShapeParams fast_p, slow_p;
    fast_p.criterion = slow_p.criterion = criterion;
    slow_p.exhaustive = true;
    LShapeFitter fast(fast_p), slow(slow_p);
    long fast_angles = 0;
    for (const auto& [id, xy] : c.xy) {
      const auto a = fast.fit(xy.first, xy.second), b = slow.fit(xy.first, xy.second);
      ASSERT_EQ(a.angle_index, b.angle_index) << stem << " cluster " << id << " " << criterion_name(criterion);
      EXPECT_DOUBLE_EQ(a.rect.yaw, b.rect.yaw);
      EXPECT_DOUBLE_EQ(a.rect.l, b.rect.l);
      fast_angles += a.evaluations;
    }
    if (criterion == LShapeCriterion::closeness) {
      EXPECT_LT(fast_angles, 100 * static_cast<long>(c.xy.size()));
    }
  }
}

}  // namespace

TEST(BoxesReal, FastSearchEqualsExhaustiveSemanticKitti) {
  expect_fast_equals_exhaustive("semkitti_00_000000.bin", "semkitti_00_000000",
                                {LShapeCriterion::closeness, LShapeCriterion::area, LShapeCriterion::variance});
  expect_fast_equals_exhaustive("semkitti_00_000001.bin", "semkitti_00_000001", {LShapeCriterion::closeness});
  expect_fast_equals_exhaustive("semkitti_00_000002.bin", "semkitti_00_000002", {LShapeCriterion::closeness});
}

TEST(BoxesReal, FastSearchEqualsExhaustiveNuscenes) {
  expect_fast_equals_exhaustive("nuscenes_LIDAR_TOP_1532402927647951.pcd.bin", "nuscenes_LIDAR_TOP_1532402927647951",
                                {LShapeCriterion::closeness, LShapeCriterion::area, LShapeCriterion::variance});
}

TEST(BoxesReal, KittiCarsMatchTheirAnnotations) {
  PSA_REQUIRE_REAL_FRAME(path, "kitti_obj_000008_fov.bin");
  PSA_REQUIRE_REAL_FRAME(gt_path, "kitti_obj_000008_fov.boxes.json");
  const auto labels = oracle_labels("kitti_obj_000008_fov");
  if (!labels) GTEST_SKIP() << "oracle clusters not found";
  psa::data::FrameRef ref;
  ref.points = path;
  const auto frame = psa::data::read_frame(ref);
  const auto gt = psa::data::read_boxes_json(gt_path);
  ASSERT_EQ(gt.size(), 6u);
  const FrameBoxesParams params;
  FrameBoxer boxer(params);
  const FrameBoxes boxes = boxer.run(frame.cloud, *labels);
  const auto matches = match_gt_boxes(frame.cloud, *labels, boxes.records, gt);
  const auto summary = summarize_matches(matches);
  ASSERT_EQ(summary.count("all"), 1u);
  const auto& all = summary.at("all");
  EXPECT_GE(all.objects, 4u);
  // Partial views of cropped cars: the boxes cover the visible part (docs/boxes.md has the per-object figures).
  EXPECT_GE(all.median_iou, 0.3);
  EXPECT_LE(all.median_yaw_90_deg, 10.0);
}
