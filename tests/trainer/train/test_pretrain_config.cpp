// psa-train's configuration: method presets, backbone variants, the lpa/box_reg switches, unknown keys, validation,
// the YAML round trip, the trajectory hash, and every shipped config under trainer/configs.
#include <gtest/gtest.h>

#include <filesystem>

#include "psa/common/config.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/train/pretrain_config.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::train {
namespace {

PretrainConfig resolve(const std::string& yaml) { return resolve_pretrain_config(config::Tree::from_yaml_string(yaml, "test")); }

std::string usage_error(const std::string& yaml) {
  try {
    resolve(yaml);
  } catch (const UsageError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no usage error for:\n" << yaml;
  return {};
}

TEST(PretrainConfig, DefaultIsPsaScOnTheReferenceBackbone) {
  const PretrainConfig c = resolve("");
  EXPECT_EQ(c.method, "psa-sc");
  EXPECT_EQ(c.model.method, "psa_sc");
  EXPECT_TRUE(c.model.box_regression);
  EXPECT_EQ(c.box_reg, "on");
  EXPECT_EQ(c.lpa, "single");
  EXPECT_EQ(c.data.lidar_aug, "single");
  EXPECT_EQ(c.model.backbone, MinkUNetConfig::reference(4));
  EXPECT_DOUBLE_EQ(c.optim.sgd.lr, 0.12);
  EXPECT_TRUE(c.optim.sgd.nesterov);
  EXPECT_DOUBLE_EQ(c.optim.grad_clip, 10);
  EXPECT_DOUBLE_EQ(c.optim.eta_min_ratio, 1e-3);
}

TEST(PretrainConfig, MethodPresetsSetModelAndLpa) {
  PretrainConfig c = resolve("method: sc\n");
  EXPECT_FALSE(c.model.box_regression);
  EXPECT_EQ(c.lpa, "off");
  EXPECT_EQ(c.data.lidar_aug, "off");
  EXPECT_EQ(c.box_reg, "off");
  c = resolve("method: dc\n");
  EXPECT_EQ(c.model.pooling, ContrastPooling::scene);
  EXPECT_DOUBLE_EQ(c.model.temperature, 0.1);
  EXPECT_EQ(c.model.queue_size, 8152);
  c = resolve("method: psa_dc\n");  // underscore spelling accepted
  EXPECT_TRUE(c.model.box_regression);
  EXPECT_EQ(c.lpa, "single");
  EXPECT_EQ(c.model.pooling, ContrastPooling::scene);
  c = resolve("method: sc-delta\n");
  EXPECT_TRUE(c.model.delta_heads);
  EXPECT_FALSE(c.model.box_regression);
}

TEST(PretrainConfig, ExplicitKeysOverrideThePreset) {
  const PretrainConfig c = resolve("method: dc\nbackbone: tiny\nmodel:\n  temperature: 0.2\n  pooling: cluster\n  backbone:\n    widths: [8, 8, 8, 8, 8, 8, 8, 8, 8]\n");
  EXPECT_DOUBLE_EQ(c.model.temperature, 0.2);
  EXPECT_EQ(c.model.pooling, ContrastPooling::cluster);
  EXPECT_EQ(c.model.backbone.widths, std::vector<int>(9, 8));
  EXPECT_EQ(c.model.backbone.blocks, MinkUNetConfig::tiny(4).blocks);
}

TEST(PretrainConfig, AblationSwitches) {
  PretrainConfig c = resolve("method: psa-sc\nbox_reg: off\n");
  EXPECT_FALSE(c.model.box_regression);
  c = resolve("method: psa-sc\nlpa: mixed\n");
  EXPECT_EQ(c.data.lidar_aug, "mixed");
  c = resolve("method: sc\nlpa: single\n");  // SC + LPA
  EXPECT_EQ(c.data.lidar_aug, "single");
  c = resolve("data:\n  lidar_aug: off\nmodel:\n  box_regression: false\n");  // the long names work too
  EXPECT_EQ(c.lpa, "off");
  EXPECT_EQ(c.box_reg, "off");
  EXPECT_NE(usage_error("lpa: off\ndata:\n  lidar_aug: single\n").find("contradicts"), std::string::npos);
  EXPECT_NE(usage_error("box_reg: on\nmodel:\n  box_regression: false\n").find("contradicts"), std::string::npos);
  EXPECT_EQ(resolve("lpa: mixed\n").data.two_view.beam.mode, "mixed");
  EXPECT_NE(usage_error("lpa: single\nbeam:\n  mode: mixed\n").find("contradicts"), std::string::npos);
  EXPECT_NE(usage_error("lpa: double\n").find("off, single, mixed"), std::string::npos);
}

TEST(PretrainConfig, UnknownKeysListTheValidOnes) {
  std::string message = usage_error("optim:\n  lrr: 0.1\n");
  EXPECT_NE(message.find("optim.lrr"), std::string::npos) << message;
  EXPECT_NE(message.find("optim.lr,"), std::string::npos) << message;
  EXPECT_NE(message.find("model.temperature"), std::string::npos) << message;
  message = usage_error("methd: sc\n");
  EXPECT_NE(message.find("'methd'"), std::string::npos) << message;
}

TEST(PretrainConfig, BadValuesNameTheKey) {
  EXPECT_NE(usage_error("method: simclr\n").find("sc, dc, psa-sc"), std::string::npos);
  EXPECT_NE(usage_error("backbone: resnet\n").find("reference"), std::string::npos);
  EXPECT_NE(usage_error("optim:\n  batch_size: 0\n").find("optim.batch_size"), std::string::npos);
  EXPECT_NE(usage_error("optim:\n  epochs: 0\n").find("optim.epochs"), std::string::npos);
  EXPECT_NE(usage_error("optim:\n  schedule: per_batch\n").find("per_iteration"), std::string::npos);
  EXPECT_NE(usage_error("optim:\n  lr: -1\n").find("lr"), std::string::npos);
  EXPECT_NE(usage_error("optim:\n  lr: abc\n").find("'abc'"), std::string::npos);
  EXPECT_NE(usage_error("run:\n  device: gpu\n").find("run.device"), std::string::npos);
  EXPECT_NE(usage_error("run:\n  log_every: 0\n").find("run.log_every"), std::string::npos);
  EXPECT_NE(usage_error("model:\n  temperature: 0\n").find("temperature"), std::string::npos);
  EXPECT_NE(usage_error("data:\n  voxel_size: -0.1\n").find("voxel_size"), std::string::npos);
  EXPECT_NO_THROW(resolve("run:\n  device: cuda:1\n"));  // availability is checked when the run starts
}

TEST(PretrainConfig, YamlRoundTripAndTrajectoryHash) {
  const PretrainConfig c = resolve("method: psa-dc\nbackbone: minkunet14\noptim:\n  lr: 0.5\n  max_steps: 7\nrun:\n  seed: 3\n");
  const PretrainConfig again = resolve(c.to_yaml());
  EXPECT_EQ(again.to_yaml(), c.to_yaml());
  EXPECT_EQ(again.trajectory_hash(), c.trajectory_hash());
  EXPECT_EQ(again.model.backbone, MinkUNetConfig::minkunet14(4));
  EXPECT_DOUBLE_EQ(again.optim.sgd.lr, 0.5);

  const std::string base = "method: sc\n";
  const std::uint64_t h = resolve(base).trajectory_hash();
  EXPECT_EQ(resolve(base + "run:\n  workers: 0\n  checkpoint_every: 5\n  device: cuda\n").trajectory_hash(), h);
  EXPECT_NE(resolve(base + "run:\n  seed: 1\n").trajectory_hash(), h);
  EXPECT_NE(resolve(base + "optim:\n  lr: 0.1\n").trajectory_hash(), h);
  EXPECT_NE(resolve(base + "data:\n  seed: 1\n").trajectory_hash(), h);
  EXPECT_NE(resolve(base + "beam:\n  mount_height_m: 1.5\n").trajectory_hash(), h) << "beam.* must count";

  const auto differences = config_differences(resolve(base).to_yaml(), resolve(base + "optim:\n  lr: 0.25\n").to_yaml());
  ASSERT_EQ(differences.size(), 1u);
  EXPECT_EQ(differences[0], "optim.lr: 0.12 -> 0.25");
  EXPECT_NE(c.describe().find("optim.lr: 0.5  # "), std::string::npos) << c.describe();
}

TEST(PretrainConfig, ShippedConfigsResolve) {
  const fs::path dir = fs::path(PSA_SOURCE_DIR) / "trainer" / "configs";
  const std::vector<std::pair<std::string, std::string>> expected = {
      {"sc.yaml", "sc"}, {"dc.yaml", "dc"}, {"psa-sc.yaml", "psa-sc"}, {"psa-dc.yaml", "psa-dc"}, {"sc-delta.yaml", "sc-delta"},
      {"psa-sc-demo.yaml", "psa-sc"}};
  for (const auto& [file, method] : expected) {
    SCOPED_TRACE(file);
    ASSERT_TRUE(fs::exists(dir / file));
    const PretrainConfig c = resolve_pretrain_config(config::Tree::from_yaml_file(dir / file));
    EXPECT_EQ(c.method, method);
  }
  int ablations = 0;
  for (const auto& entry : fs::directory_iterator(dir / "ablations")) {
    SCOPED_TRACE(entry.path().string());
    config::Tree tree = config::Tree::from_yaml_file(dir / "psa-sc.yaml");
    tree.merge(config::Tree::from_yaml_file(entry.path()));
    EXPECT_NO_THROW(resolve_pretrain_config(tree));
    ++ablations;
  }
  EXPECT_GE(ablations, 3);
}

}  // namespace
}  // namespace psa::trainer::train
