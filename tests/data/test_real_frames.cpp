// The six real frames in ../shared/data/real read with the point counts its README lists.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "test_support.hpp"

namespace {

psa::data::Frame read_real(const std::filesystem::path& points) {
  return psa::data::read_frame(psa::data::frame_ref_for_file(points));
}

TEST(RealFrames, SemanticKittiScansWithLabels) {
  const std::map<std::string, std::size_t> expected = {
      {"semkitti_00_000000.bin", 124668}, {"semkitti_00_000001.bin", 124605}, {"semkitti_00_000002.bin", 124478}};
  const auto& map = psa::data::learning_map("semantickitti");
  for (const auto& [name, points] : expected) {
    PSA_REQUIRE_REAL_FRAME(path, name);
    const psa::data::Frame f = read_real(path);
    EXPECT_EQ(f.format, psa::data::FrameFormat::semantickitti) << name;
    EXPECT_EQ(f.cloud.size(), points) << name;
    ASSERT_TRUE(f.has_labels()) << name;
    EXPECT_EQ(f.labels->size(), points) << name;
    EXPECT_EQ(f.nonfinite_points, 0u) << name;
    // Every raw id in the real labels is known to the learning map, and ground classes are present.
    std::size_t ground = 0;
    for (std::uint16_t raw : f.labels->semantic) {
      EXPECT_TRUE(map.knows(raw)) << name << " raw " << raw;
      ground += map.is_ground(raw) ? 1 : 0;
    }
    EXPECT_GT(ground, points / 4) << name;
    // KITTI remission is 0-1.
    EXPECT_LE(*std::max_element(f.cloud.intensity.begin(), f.cloud.intensity.end()), 1.0f) << name;
  }
}

TEST(RealFrames, KittiObjectFrame) {
  PSA_REQUIRE_REAL_FRAME(path, "kitti_obj_000008_fov.bin");
  const psa::data::Frame f = read_real(path);
  EXPECT_EQ(f.format, psa::data::FrameFormat::kitti);
  EXPECT_EQ(f.cloud.size(), 17238u);
  EXPECT_FALSE(f.has_labels());
}

TEST(RealFrames, NuscenesFrameHas32Rings) {
  PSA_REQUIRE_REAL_FRAME(path, "nuscenes_LIDAR_TOP_1532402927647951.pcd.bin");
  const psa::data::Frame f = read_real(path);
  EXPECT_EQ(f.format, psa::data::FrameFormat::nuscenes);
  EXPECT_EQ(f.id, "nuscenes_LIDAR_TOP_1532402927647951");
  EXPECT_EQ(f.cloud.size(), 34688u);
  ASSERT_TRUE(f.cloud.has_ring());
  EXPECT_EQ(*std::max_element(f.cloud.ring.begin(), f.cloud.ring.end()), 31);
  EXPECT_GT(*std::max_element(f.cloud.intensity.begin(), f.cloud.intensity.end()), 1.0f);  // 0-255 scale
}

TEST(RealFrames, OusterFrameRingsFromRows) {
  PSA_REQUIRE_REAL_FRAME(path, "ouster128_000000.bin");
  const psa::data::FrameRef ref = psa::data::frame_ref_for_file(path);
  ASSERT_FALSE(ref.rings.empty()) << "the .bin.ring.u16 side file was not found";
  const psa::data::Frame f = psa::data::read_frame(ref);
  ASSERT_EQ(f.cloud.size(), 240000u);
  ASSERT_TRUE(f.cloud.has_ring());
  std::size_t no_return = 0;
  for (std::size_t i = 0; i < f.cloud.size(); ++i) {
    EXPECT_EQ(f.cloud.ring[i], i / 1875) << i;
    if (f.cloud.x[i] == 0 && f.cloud.y[i] == 0 && f.cloud.z[i] == 0) ++no_return;
    if (::testing::Test::HasFailure()) break;
  }
  EXPECT_EQ(no_return, 34102u);
}

TEST(RealFrames, DiscoveryOfTheRealFolder) {
  PSA_REQUIRE_REAL_FRAME(readme, "README.md");
  const auto frames = psa::data::discover_frames(readme.parent_path());
  std::map<std::string, std::size_t> counts;
  for (const auto& ref : frames) counts[ref.id] = psa::data::read_frame(ref).cloud.size();
  const std::map<std::string, std::size_t> expected = {
      {"kitti_obj_000008_fov", 17238}, {"nuscenes_LIDAR_TOP_1532402927647951", 34688},
      {"ouster128_000000", 240000},    {"semkitti_00_000000", 124668},
      {"semkitti_00_000001", 124605},  {"semkitti_00_000002", 124478}};
  EXPECT_EQ(counts, expected);
}

}  // namespace
