// GT-box sampling: the database keeps each labelled object with its points (classes and a point floor), pasting adds
// objects where they collide with nothing, replaces the scene's points inside them, and repeats with the seed.
#include <gtest/gtest.h>

#include "psa/common/box_overlap.hpp"
#include "psa/trainer/det/gt_sampling.hpp"

namespace psa::trainer::det {
namespace {

data::GtBox gt(const char* name, double x, double y, double l = 4, double w = 1.8) {
  data::GtBox g;
  g.name = name;
  g.box.cx = x, g.box.cy = y, g.box.cz = -1.0, g.box.l = l, g.box.w = w, g.box.h = 1.5, g.box.yaw = 0;
  return g;
}

void fill(PointCloud& c, const data::GtBox& g, int n) {
  for (int k = 0; k < n; ++k)
    c.push_back(static_cast<float>(g.box.cx - 1.5 + 3.0 * k / n), static_cast<float>(g.box.cy), static_cast<float>(g.box.cz), 0.7F);
}

TEST(GtSampling, DatabaseAndPasting) {
  // Source frame: two cars far from the scene below, one pedestrian, one van (not a class), one sparse car.
  PointCloud source;
  const std::vector<data::GtBox> source_boxes = {gt("Car", 40, 10), gt("Car", 40, -10), gt("Pedestrian", 30, 5, 0.6, 0.6), gt("Van", 50, 0),
                                                 gt("Car", 60, 0)};
  fill(source, source_boxes[0], 30);
  fill(source, source_boxes[1], 40);
  for (int k = 0; k < 8; ++k) source.push_back(30.0F, 5.0F + 0.01F * static_cast<float>(k), -1.0F, 0.5F);
  fill(source, source_boxes[3], 30);
  fill(source, source_boxes[4], 3);
  GtDatabase db;
  db.add_frame(source, source_boxes, {"Car", "Pedestrian", "Cyclist"}, 5);
  EXPECT_EQ(db.objects("Car").size(), 2u);  // the 3-point car is left out
  EXPECT_EQ(db.objects("Pedestrian").size(), 1u);
  EXPECT_TRUE(db.objects("Van").empty());
  EXPECT_EQ(db.objects("Car")[1].points.size(), 40u);
  EXPECT_EQ(db.size(), 3u);

  // Scene: a car at (40, 10) already (it collides with the first database car) and ground points everywhere.
  PointCloud scene;
  std::vector<data::GtBox> boxes = {gt("Car", 40, 9)};
  for (double x = 0; x < 70; x += 1.0)
    for (double y = -20; y < 20; y += 1.0) scene.push_back(static_cast<float>(x), static_cast<float>(y), -1.0F, 0.1F);
  const std::size_t before = scene.size();
  GtSamplingParams p;
  p.per_class = {{"Car", 5}, {"Pedestrian", 3}};
  augment::Rng rng(4);
  const std::size_t pasted = paste_gt_objects(scene, boxes, db, p, rng);
  // Only the second car (at (40, -10)) and the pedestrian fit; every draw of the first car collides.
  EXPECT_EQ(pasted, 2u);
  ASSERT_EQ(boxes.size(), 3u);
  for (std::size_t a = 0; a < boxes.size(); ++a)
    for (std::size_t b = a + 1; b < boxes.size(); ++b) EXPECT_EQ(bev_intersection_area(boxes[a].box, boxes[b].box), 0.0);
  // Inside each pasted box lie exactly the database object's points (the scene's were removed).
  for (std::size_t k = 1; k < boxes.size(); ++k) {
    std::size_t inside = 0;
    for (std::size_t i = 0; i < scene.size(); ++i) inside += boxes[k].box.contains(scene.x[i], scene.y[i], scene.z[i]) ? 1 : 0;
    EXPECT_EQ(inside, boxes[k].name == "Car" ? 40u : 8u) << boxes[k].name;
  }
  EXPECT_NE(scene.size(), before);
  // Same seed, same result; disabled or an empty database: nothing.
  PointCloud again_scene;
  for (double x = 0; x < 70; x += 1.0)
    for (double y = -20; y < 20; y += 1.0) again_scene.push_back(static_cast<float>(x), static_cast<float>(y), -1.0F, 0.1F);
  std::vector<data::GtBox> again_boxes = {gt("Car", 40, 9)};
  augment::Rng again(4);
  paste_gt_objects(again_scene, again_boxes, db, p, again);
  EXPECT_EQ(again_scene.x, scene.x);
  p.enabled = false;
  EXPECT_EQ(paste_gt_objects(scene, boxes, db, p, rng), 0u);
  p.enabled = true;
  EXPECT_EQ(paste_gt_objects(scene, boxes, GtDatabase{}, p, rng), 0u);
}

}  // namespace
}  // namespace psa::trainer::det
