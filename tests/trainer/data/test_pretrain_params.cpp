#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "psa/common/config.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/data/pretrain_data_params.hpp"

namespace psa::trainer {
namespace {

TEST(PretrainDataParams, DefaultsFollowTheReference) {
  PretrainDataParams p;
  EXPECT_NO_THROW(p.validate());
  EXPECT_DOUBLE_EQ(p.voxel_size, 0.1);
  EXPECT_EQ(p.max_voxels, 20000);
  EXPECT_EQ(p.min_box_points, 20);
  EXPECT_FALSE(p.use_rejected_clusters);
  EXPECT_FALSE(p.skip_bad);
  const auto v = p.voxelize_params();
  EXPECT_EQ(v.rounding, VoxelRounding::nearest);
  EXPECT_EQ(v.reduction, VoxelReduction::random_point);
  EXPECT_EQ(v.max_voxels, 20000);
  const auto tv = p.resolved_two_view();
  EXPECT_TRUE(tv.beam_augmentation);
  EXPECT_EQ(tv.beam.mode, "single");
}

TEST(PretrainDataParams, LidarAugSwitchMapsToTwoViewParams) {
  augment::TwoViewParams tv;
  apply_lidar_aug_switch(tv, "off");
  EXPECT_FALSE(tv.beam_augmentation);
  apply_lidar_aug_switch(tv, "mixed");
  EXPECT_TRUE(tv.beam_augmentation);
  EXPECT_EQ(tv.beam.mode, "mixed");
  apply_lidar_aug_switch(tv, "single");
  EXPECT_EQ(tv.beam.mode, "single");
  EXPECT_THROW(apply_lidar_aug_switch(tv, "double"), UsageError);
}

TEST(PretrainDataParams, RejectsBadValuesNamingThem) {
  const auto expect_bad = [](auto edit, const std::string& needle) {
    PretrainDataParams p;
    edit(p);
    try {
      p.validate();
      ADD_FAILURE() << "accepted bad " << needle;
    } catch (const UsageError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_bad([](PretrainDataParams& p) { p.voxel_size = 0; }, "voxel_size");
  expect_bad([](PretrainDataParams& p) { p.voxel_size = std::numeric_limits<double>::quiet_NaN(); }, "voxel_size");
  expect_bad([](PretrainDataParams& p) { p.voxel_size = std::numeric_limits<double>::infinity(); }, "voxel_size");
  expect_bad([](PretrainDataParams& p) { p.max_voxels = -1; }, "max_voxels");
  expect_bad([](PretrainDataParams& p) { p.min_box_points = -3; }, "min_box_points");
  expect_bad([](PretrainDataParams& p) { p.max_retries = -1; }, "max_retries");
  expect_bad([](PretrainDataParams& p) { p.voxel_rounding = "ceil"; }, "ceil");
  expect_bad([](PretrainDataParams& p) { p.voxel_reduction = "max"; }, "max");
  expect_bad([](PretrainDataParams& p) { p.format = "las"; }, "las");
  expect_bad([](PretrainDataParams& p) { p.lidar_aug = "on"; }, "on");
  expect_bad([](PretrainDataParams& p) { p.two_view.beam.sensors = "nosuchsensor"; }, "nosuchsensor");
}

TEST(PretrainDataParams, BindsDataAndBeamKeys) {
  PretrainDataParams p;
  auto tree = config::Tree::from_yaml_string(
      "data:\n  voxel_size: 0.2\n  max_voxels: 500\n  lidar_aug: mixed\n  skip_bad: true\nbeam:\n  mixed_sectors: 3\n",
      "test.yaml");
  config::Params::apply_sections(tree, p.bind());
  EXPECT_DOUBLE_EQ(p.voxel_size, 0.2);
  EXPECT_EQ(p.max_voxels, 500);
  EXPECT_TRUE(p.skip_bad);
  EXPECT_EQ(p.two_view.beam.mixed_sectors, 3);
  EXPECT_EQ(p.resolved_two_view().beam.mode, "mixed");

  PretrainDataParams q;
  auto typo = config::Tree::from_yaml_string("data:\n  voxel_sise: 0.2\n", "typo.yaml");
  EXPECT_THROW(config::Params::apply_sections(typo, q.bind()), UsageError);
  auto bad_choice = config::Tree::from_yaml_string("data:\n  lidar_aug: sometimes\n", "choice.yaml");
  EXPECT_THROW(config::Params::apply_sections(bad_choice, q.bind()), UsageError);
}

}  // namespace
}  // namespace psa::trainer
