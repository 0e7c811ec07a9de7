#include <gtest/gtest.h>

#include "data_test_helpers.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/learning_map.hpp"

namespace {
using psa::data::LearningMap;

TEST(LearningMap, SemanticKitti) {
  const LearningMap& m = psa::data::learning_map("semantickitti");
  EXPECT_EQ(m.dataset(), "semantickitti");
  EXPECT_EQ(m.num_classes(), 20);
  EXPECT_EQ(m.ignore_id(), 0);
  EXPECT_EQ(m.map(252), 1);
  EXPECT_EQ(m.map(40), 9);
  EXPECT_EQ(m.map(60), 9);  // lane-marking -> road
  EXPECT_EQ(m.map(13), 5);  // bus -> other-vehicle
  EXPECT_EQ(m.map(259), 5);
  EXPECT_EQ(m.map(81), 19);
  EXPECT_EQ(m.map(52), 0);
  EXPECT_EQ(m.map(1), 0);
  EXPECT_EQ(m.map(77), 0);  // not in the table -> ignore
  EXPECT_FALSE(m.knows(77));
  EXPECT_TRUE(m.knows(99));
  EXPECT_EQ(m.class_name(1), "car");
  EXPECT_EQ(m.class_name(19), "traffic-sign");
  EXPECT_EQ(m.raw_name(252), "moving-car");
  EXPECT_EQ(m.raw_name(77), "");
  EXPECT_EQ(m.raw_ids().size(), 34u);
  EXPECT_EQ(m.ground_raw_ids(), (std::vector<std::uint16_t>{40, 44, 48, 49, 60, 72}));
  EXPECT_TRUE(m.is_ground(72));
  EXPECT_FALSE(m.is_ground(70));
  EXPECT_EQ(m.map_all({10, 252, 40, 0}), (std::vector<std::uint16_t>{1, 1, 9, 0}));
}

TEST(LearningMap, InstanceBitsAreCaught) {
  const LearningMap& m = psa::data::learning_map("semantickitti");
  const std::uint32_t packed = psa::data::make_label(10, 3);
  psa::test::expect_psa_error([&] { m.map(packed); }, {"exceeds 65535", "semantic_of"});
  EXPECT_EQ(m.map(psa::data::semantic_of(packed)), 1);
  EXPECT_THROW(m.class_name(20), psa::Error);
  EXPECT_THROW(m.class_name(-1), psa::Error);
}

TEST(LearningMap, Nuscenes) {
  const LearningMap& m = psa::data::learning_map("nuscenes");
  EXPECT_EQ(m.num_classes(), 17);
  EXPECT_EQ(m.map(17), 4);
  EXPECT_EQ(m.class_name(4), "car");
  EXPECT_EQ(m.map(2), 7);
  EXPECT_EQ(m.map(9), 1);
  EXPECT_EQ(m.map(31), 0);
  EXPECT_EQ(m.map(30), 16);
  EXPECT_EQ(m.class_name(16), "vegetation");
  EXPECT_EQ(m.raw_name(17), "vehicle.car");
  EXPECT_EQ(m.raw_ids().size(), 32u);
}

TEST(LearningMap, WaymoClassNames) {
  const LearningMap& m = psa::data::learning_map("waymo");
  EXPECT_EQ(m.num_classes(), 23);
  EXPECT_EQ(m.class_name(0), "UNDEFINED");
  EXPECT_EQ(m.class_name(18), "ROAD");
  EXPECT_EQ(m.class_name(22), "SIDEWALK");
  EXPECT_EQ(m.map(7), 7);
}

TEST(LearningMap, UnknownDatasetIsAUsageError) {
  EXPECT_THROW(psa::data::learning_map("kitti360"), psa::UsageError);
  EXPECT_EQ(psa::data::learning_map_names(), (std::vector<std::string>{"semantickitti", "nuscenes", "waymo"}));
}

TEST(LearningMap, BadYamlIsRejectedWithReasons) {
  const auto expect_bad = [](const std::string& yaml, const std::string& part) {
    psa::test::expect_psa_error([&] { LearningMap::from_yaml(yaml, "m.yaml"); }, {"m.yaml", part});
  };
  const std::string head = "dataset: t\nignore_id: 0\nclasses: [a, b]\n";
  expect_bad("dataset: t\nclasses: [a]\nlearning_map: {0: 0}\n", "lacks 'ignore_id'");
  expect_bad(head + "learning_map: {0: 2}\n", "maps to 2");
  expect_bad(head + "learning_map: {70000: 1}\n", "outside 0..65535");
  expect_bad(head + "learning_map: {0: 0, 0: 1}\n", "appears twice");
  expect_bad(head + "learning_map: {0: x}\n", "not a valid value");
  expect_bad(head + "learning_map: {0: 1}\nground_raw_ids: [5]\n", "ground raw id 5");
  expect_bad(head + "learning_map: {0: 1}\nraw_names: {3: z}\n", "raw id 3");
  expect_bad(head + "learning_map: {0: 1}\ncolour: red\n", "unknown key 'colour'");
  expect_bad("dataset: t\nignore_id: 5\nclasses: [a]\nlearning_map: {0: 0}\n", "ignore_id 5");
  expect_bad("[1, 2]", "mapping");
  expect_bad("dataset: [unclosed", "invalid YAML");
  const LearningMap ok = LearningMap::from_yaml(head + "learning_map: {3: 1, 0: 0}\n", "m.yaml");
  EXPECT_EQ(ok.map(3), 1);
  EXPECT_EQ(ok.map(2), 0);
  EXPECT_TRUE(ok.ground_raw_ids().empty());
}

}  // namespace
