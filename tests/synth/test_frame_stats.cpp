#include <gtest/gtest.h>

#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/synth/frame_stats.hpp"
#include "psa/synth/ray_caster.hpp"
#include "psa/synth/scene_generator.hpp"
#include "test_support.hpp"

using namespace psa::synth;

TEST(FrameStats, RingEstimateRecoversTheRenderedRings) {
  const auto& sensor = psa::data::sensor_by_name("v64");
  Rng scene_rng(21);
  const Scene scene = generate_scene({}, sensor, 2, scene_rng);
  Rng rng(1);
  const RenderedFrame f = render_frame(scene, sensor, 0, {}, rng);
  psa::PointCloud no_ring = f.cloud;
  no_ring.ring.clear();
  const auto est = estimate_rings(no_ring);
  std::size_t agree = 0;
  for (std::size_t i = 0; i < est.size(); ++i) agree += est[i] == f.cloud.ring[i];
  // Floating outliers can sit at any azimuth, so allow a handful of disagreements at ring starts.
  EXPECT_GT(static_cast<double>(agree), 0.99 * static_cast<double>(est.size()));
  EXPECT_EQ(est.back(), 63);
}

TEST(FrameStats, RealKittiFrameHas64Rings) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000000.bin");
  PSA_REQUIRE_REAL_FRAME(label, "semkitti_00_000000.label");
  const auto cloud = psa::data::read_kitti_bin(bin);
  const auto labels = psa::data::read_semantickitti_labels(label, static_cast<std::int64_t>(cloud.size()));
  const FrameStats s = compute_frame_stats(cloud, &labels);
  EXPECT_EQ(s.points, 124668u);
  EXPECT_EQ(s.rings, 64u);
  EXPECT_NEAR(s.ground_share, 0.5444, 1e-3);
  EXPECT_GE(s.ring_min, 1100u);
  EXPECT_LE(s.ring_max, 2200u);
  EXPECT_GT(s.clusters, 30u);
}

TEST(FrameStats, SmallCloudsAndErrors) {
  psa::PointCloud c;
  EXPECT_EQ(compute_frame_stats(c, nullptr).points, 0u);
  // Two blobs of 30 points 5 m apart, plus a 5-point blob that is too small to count.
  std::vector<std::uint32_t> labels;
  for (int b = 0; b < 3; ++b)
    for (int i = 0; i < (b == 2 ? 5 : 30); ++i) {
      c.push_back(static_cast<float>(5 * b + 0.01 * i), 1.0f, 0.0f, 0.5f);
      labels.push_back(psa::data::make_label(10, static_cast<std::uint16_t>(b + 1)));
    }
  c.push_back(0.0f, 0.0f, -1.7f, 0.2f);
  labels.push_back(psa::data::make_label(40, 0));
  const FrameStats s = compute_frame_stats(c, &labels);
  EXPECT_EQ(s.points, 66u);
  EXPECT_EQ(s.clusters, 2u);
  EXPECT_EQ(s.instances, 2u);
  EXPECT_NEAR(s.ground_share, 1.0 / 66, 1e-12);
  EXPECT_NEAR(s.mean_intensity, (65 * 0.5 + 0.2) / 66, 1e-6);
  labels.pop_back();
  EXPECT_THROW(compute_frame_stats(c, &labels), psa::Error);
}
