// Detection samples: class mapping, the detection range, and augmentations that move the boxes exactly with the
// points (every point inside a box before is inside it after), seeded and repeatable.
#include <gtest/gtest.h>

#include <cmath>

#include "psa/common/error.hpp"
#include "psa/trainer/det/detection_sample.hpp"

namespace psa::trainer::det {
namespace {

data::GtBox gt(const char* name, double x, double y, double l, double w, double h, double yaw) {
  data::GtBox g;
  g.name = name;
  g.box.cx = x, g.box.cy = y, g.box.cz = -1.73 + 0.5 * h, g.box.l = l, g.box.w = w, g.box.h = h, g.box.yaw = yaw;
  return g;
}

// A grid of points filling each box, plus ground and a few points out of range.
PointCloud fill(const std::vector<data::GtBox>& boxes) {
  PointCloud c;
  for (const auto& g : boxes) {
    const Box3D& b = g.box;
    const double co = std::cos(b.yaw), si = std::sin(b.yaw);
    for (double u = -0.45; u <= 0.45; u += 0.15)
      for (double v = -0.45; v <= 0.45; v += 0.15)
        for (double t = -0.45; t <= 0.45; t += 0.15)
          c.push_back(static_cast<float>(b.cx + co * u * b.l - si * v * b.w), static_cast<float>(b.cy + si * u * b.l + co * v * b.w),
                      static_cast<float>(b.cz + t * b.h), 0.5F);
  }
  for (double x = 1; x < 60; x += 1.0) c.push_back(static_cast<float>(x), 0.0F, -1.73F, 0.1F);
  c.push_back(100.0F, 0.0F, -1.0F, 0.1F);   // beyond x_max
  c.push_back(10.0F, 0.0F, 3.0F, 0.1F);     // above z_max
  c.push_back(-5.0F, 0.0F, -1.0F, 0.1F);    // behind x_min
  return c;
}

std::size_t inside(const PointCloud& c, const Box3D& b) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < c.size(); ++i) n += b.contains(c.x[i], c.y[i], c.z[i], 1e-4) ? 1 : 0;
  return n;
}

const std::vector<data::GtBox> kBoxes = {gt("Car", 15, 3, 4, 1.8, 1.5, 0.3), gt("Pedestrian", 20, -4, 0.6, 0.6, 1.7, 1.0),
                                         gt("Van", 25, 5, 5, 2, 2, 0), gt("Cyclist", 30, -8, 1.8, 0.6, 1.7, -2.0)};

TEST(DetectionSample, ClassesAndRange) {
  const PointCloud cloud = fill(kBoxes);
  const DetectionSample s = make_detection_sample(cloud, kBoxes, {}, {}, nullptr);
  ASSERT_EQ(s.objects.size(), 3u);  // the Van is background
  EXPECT_EQ(s.objects[0].cls, 0);
  EXPECT_EQ(s.objects[1].cls, 1);
  EXPECT_EQ(s.objects[2].cls, 2);
  EXPECT_EQ(s.objects[0].box.cx, 15.0);
  EXPECT_EQ(s.points.size(), cloud.size() - 3);  // the three points out of range are gone
  EXPECT_EQ(s.targets.index.size(0), 3);
  EXPECT_GT(s.voxels.voxels(), 100);
  // NaN points are dropped; a non-finite box is an error naming it; an empty cloud gives an empty sample.
  PointCloud with_nan = cloud;
  with_nan.push_back(NAN, 0.0F, 0.0F, 0.0F);
  EXPECT_EQ(make_detection_sample(with_nan, kBoxes, {}, {}, nullptr).points.size(), s.points.size());
  auto bad = kBoxes;
  bad[1].box.yaw = NAN;
  EXPECT_THROW(make_detection_sample(cloud, bad, {}, {}, nullptr), Error);
  augment::Rng rng(1);
  const DetectionSample empty = make_detection_sample({}, kBoxes, {}, {}, &rng);
  EXPECT_EQ(empty.voxels.voxels(), 0);
  EXPECT_EQ(empty.objects.size(), 3u);
}

TEST(DetectionSample, AugmentationMovesBoxesWithPoints) {
  const PointCloud cloud = fill(kBoxes);
  const DetectionSample plain = make_detection_sample(cloud, kBoxes, {}, {}, nullptr);
  DetectionAugmentParams always;
  always.flip_probability = 1.0;  // every transform active
  bool rotated = false;
  for (std::uint64_t seed = 0; seed < 6; ++seed) {
    augment::Rng rng(seed);
    const DetectionSample a = make_detection_sample(cloud, kBoxes, {}, always, &rng);
    for (std::size_t k = 0; k < a.objects.size(); ++k) {
      EXPECT_EQ(inside(a.points, a.objects[k].box), inside(plain.points, plain.objects[k].box)) << "seed " << seed << " box " << k;
      EXPECT_NEAR(a.objects[k].box.l / plain.objects[k].box.l, a.objects[0].box.l / plain.objects[0].box.l, 1e-9);  // one scale for all
    }
    const double scale = a.objects[0].box.l / plain.objects[0].box.l;
    EXPECT_GE(scale, 0.95 - 1e-9);
    EXPECT_LE(scale, 1.05 + 1e-9);
    rotated = rotated || std::abs(wrap_angle(a.objects[0].box.yaw + plain.objects[0].box.yaw)) > 0.01;
    // Same seed, same sample.
    augment::Rng again(seed);
    const DetectionSample b = make_detection_sample(cloud, kBoxes, {}, always, &again);
    EXPECT_EQ(b.points.x, a.points.x);
    EXPECT_EQ(b.objects[2].box.yaw, a.objects[2].box.yaw);
  }
  EXPECT_TRUE(rotated);
  // The flip alone: y -> -y, heading -> -heading.
  DetectionAugmentParams flip_only;
  flip_only.flip_probability = 1.0;
  flip_only.max_rotation_rad = 0.0;
  flip_only.scale_low = flip_only.scale_high = 1.0;
  augment::Rng rng(9);
  const DetectionSample f = make_detection_sample(cloud, kBoxes, {}, flip_only, &rng);
  for (std::size_t k = 0; k < f.objects.size(); ++k) {
    EXPECT_NEAR(f.objects[k].box.cy, -plain.objects[k].box.cy, 1e-12);
    EXPECT_NEAR(f.objects[k].box.cx, plain.objects[k].box.cx, 1e-12);
    EXPECT_NEAR(std::abs(wrap_angle(f.objects[k].box.yaw + plain.objects[k].box.yaw)), 0.0, 1e-12);
  }
}

}  // namespace
}  // namespace psa::trainer::det
