// psa-detect end to end on psa-synth's KITTI layout: train (with a frozen-backbone warm-up), predict label_2 files
// that psa-eval scores, resume bit for bit, start from a backbone.pt (loaded and, while frozen, left exactly as it
// was: weights and batch-norm statistics), and bad input. Plus the one-cycle schedule.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/interop/minkunet_layout.hpp"
#include "psa/trainer/interop/torch_save.hpp"
#include "psa/trainer/det/detect_train.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "test_support.hpp"

namespace psa::trainer::det {
namespace {

namespace fs = std::filesystem;
using test::run_command;
using test::tool;

TEST(OneCycle, RisesToThePeakAndFallsFarBelowTheStart) {
  DetectTrainParams p;
  p.lr = 0.01;
  const std::int64_t total = 100;
  EXPECT_NEAR(one_cycle_lr(p, 0, total), 0.001, 1e-12);             // lr / div_factor
  EXPECT_NEAR(one_cycle_lr(p, 40, total), 0.01, 1e-12);             // the peak at pct_start
  EXPECT_LT(one_cycle_lr(p, 99, total), 0.01 * 0.002);              // near lr / div / 1e4 at the end
  EXPECT_GT(one_cycle_lr(p, 20, total), one_cycle_lr(p, 10, total));
  EXPECT_NEAR(one_cycle_beta1(p, 0, total), 0.95, 1e-12);
  EXPECT_NEAR(one_cycle_beta1(p, 40, total), 0.85, 1e-12);
  EXPECT_GT(one_cycle_beta1(p, 99, total), 0.949);
  p.pct_start = 1.0;
  EXPECT_THROW(p.validate(), UsageError);
}

class DetectCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tmp_ = std::make_unique<test::TempDir>();
    const auto r = run_command(tool("psa-synth") + " -q --kitti --sequences 3 --frames 2 --seed 8 --out " + (*tmp_ / "synth").string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() { tmp_.reset(); }
  static fs::path split() { return *tmp_ / "synth" / "kitti" / "training"; }
  static std::string train(const fs::path& out, const std::string& extra) {
    return tool("psa-detect") + " train -q --threads 1 --dataset " + split().string() + " --out " + out.string() +
           " --set model.backbone=tiny --set model.bev_channels=8 --set grid.x_max=40 --set grid.y_min=-20 --set grid.y_max=20"
           " --set train.batch_size=2 --set train.max_steps=6 --set train.checkpoint_every=3 " + extra;
  }
  static std::unique_ptr<test::TempDir> tmp_;
};
std::unique_ptr<test::TempDir> DetectCli::tmp_;

TEST_F(DetectCli, TrainsPredictsAndIsScored) {
  const fs::path run = *tmp_ / "run";
  auto r = run_command(train(run, "--set train.warmup_steps=2"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto log = train::JsonlLog::read(run / "log.jsonl");
  ASSERT_EQ(log.size(), 6u);
  EXPECT_TRUE(log[0]["frozen_backbone"].get<bool>());
  EXPECT_TRUE(log[1]["frozen_backbone"].get<bool>());
  EXPECT_FALSE(log[2]["frozen_backbone"].get<bool>());
  for (const char* key : {"loss", "loss_heatmap", "loss_regression", "lr", "beta1", "grad_norm", "objects", "voxels"})
    EXPECT_TRUE(log.back().contains(key)) << key;
  EXPECT_TRUE(fs::exists(run / "model.pt"));
  EXPECT_TRUE(fs::exists(run / "config.yaml"));
  EXPECT_EQ(read_detection_model_config(run / "model.pt").classes, (std::vector<std::string>{"Car", "Pedestrian", "Cyclist"}));

  const fs::path pred = *tmp_ / "pred";
  r = run_command(tool("psa-detect") + " predict -q --threads 1 --model " + (run / "model.pt").string() + " --dataset " + split().string() +
                  " --out " + pred.string() + " --set predict.min_score=0.01");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::size_t files = 0, objects = 0;
  for (const auto& e : fs::directory_iterator(pred)) {
    ++files;
    for (const auto& o : data::read_kitti_label(e.path())) {
      ++objects;
      ASSERT_TRUE(o.score.has_value());
      EXPECT_GE(*o.score, 0.01);
      EXPECT_TRUE(o.type == "Car" || o.type == "Pedestrian" || o.type == "Cyclist") << o.type;
      EXPECT_GE(o.bbox[0], 0.0);
      EXPECT_LE(o.bbox[2], 1241.0);
    }
  }
  EXPECT_EQ(files, 6u);
  EXPECT_GT(objects, 0u);
  r = run_command(tool("psa-eval") + " -q --task detection --gt " + split().string() + " --pred " + pred.string() + " --out " +
                  (*tmp_ / "eval").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Car AP@0.70"), std::string::npos) << r.out;
}

TEST_F(DetectCli, ResumeContinuesBitForBit) {
  const fs::path whole = *tmp_ / "whole", split_run = *tmp_ / "split";
  ASSERT_EQ(run_command(train(whole, "")).exit_code, 0);
  // A run cut after its step-3 checkpoint: the same run with the later checkpoints and the model removed (the
  // one-cycle schedule depends on max_steps, so a shorter run would not be the same run).
  auto r = run_command(train(split_run, ""));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  fs::remove(split_run / "checkpoints" / "last.ckpt");
  fs::remove(split_run / "checkpoints" / "step-00000006.ckpt");
  fs::remove(split_run / "model.pt");
  r = run_command(train(split_run, "--resume"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto a = train::JsonlLog::read(whole / "log.jsonl"), b = train::JsonlLog::read(split_run / "log.jsonl");
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(b.size(), 6u);
  for (std::size_t i = 3; i < 6; ++i) {
    EXPECT_EQ(b[i]["loss"].get<double>(), a[i]["loss"].get<double>()) << "step " << i + 1;
    EXPECT_EQ(b[i]["lr"].get<double>(), a[i]["lr"].get<double>());
  }
  const DetectionModel x = load_detection_model(whole / "model.pt"), y = load_detection_model(split_run / "model.pt");
  const auto px = x->named_parameters(), py = y->named_parameters();
  for (const auto& item : px) EXPECT_TRUE(at::equal(item.value(), py[item.key()])) << item.key();
  // Another configuration refuses --resume.
  r = run_command(train(split_run, "--resume --set train.lr=0.01"));
  EXPECT_EQ(r.exit_code, 2);
}

TEST_F(DetectCli, PretrainedBackboneStaysFrozenDuringTheWarmUp) {
  at::manual_seed(11);
  MinkUNet backbone(MinkUNetConfig::tiny());
  {
    // Non-trivial batch-norm statistics, so an update of them would show.
    at::NoGradGuard no_grad;
    for (auto& b : backbone->named_buffers())
      if (b.key().find("running_mean") != std::string::npos) b.value().uniform_(-0.5, 0.5);
  }
  const fs::path ckpt = *tmp_ / "backbone.pt", pth = *tmp_ / "backbone_minkowski.pth";
  save_checkpoint(*backbone, ckpt);
  // The same backbone as a Python state_dict in the reference layout (psa-export's output) starts the same run.
  psa::trainer::interop::write_torch_save_state_dict(psa::trainer::interop::export_minkunet(*backbone, {}), "model", pth);
  DetectionModel trained{nullptr};
  for (const fs::path& file : {pth, ckpt}) {
    const fs::path run = *tmp_ / ("frozen_" + file.extension().string().substr(1));
    const auto r = run_command(train(run, "--pretrained " + file.string() + " --set train.warmup_steps=6"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    trained = load_detection_model(run / "model.pt");
    const MinkUNet stored = load_minkunet(ckpt);
    // Every backbone tensor, parameters and buffers, is the checkpoint's, bit for bit; the head did train.
    const auto tp = trained->backbone()->named_parameters(), sp = stored->named_parameters();
    ASSERT_EQ(tp.size(), sp.size());
    for (const auto& item : sp) EXPECT_TRUE(at::equal(item.value(), tp[item.key()])) << item.key() << " from " << file;
    const auto tb = trained->backbone()->named_buffers(), sb = stored->named_buffers();
    for (const auto& item : sb) EXPECT_TRUE(at::equal(item.value(), tb[item.key()])) << item.key() << " from " << file;
  }
  DetectionModel fresh(trained->config());
  bool head_changed = false;
  const auto fresh_head = fresh->head_parameters(), trained_head = trained->head_parameters();
  for (std::size_t i = 0; i < fresh_head.size(); ++i) head_changed = head_changed || !at::equal(fresh_head[i], trained_head[i]);
  EXPECT_TRUE(head_changed);
}

// Two ranks with one frame each train what one process trains with both: the losses are normalised over every
// rank's frames and the gradients summed (the first step's loss and gradient norm agree to float rounding), the
// backbone's batch norm is synchronised, and the later steps follow (Adam turns rounding-level gradient
// differences into updates of the order of the learning rate, so they are compared more loosely). Without the
// 2-D trunk (bev_layers 0), whose batch norm is per rank. And a frozen warm-up leaves a pretrained backbone
// exactly as it was on two ranks too (the gradient reducer's zeros for frozen parameters must not reach AdamW).
TEST_F(DetectCli, TwoRanksMatchOneProcessWithTheWholeBatch) {
  const fs::path one = *tmp_ / "dp-one", two = *tmp_ / "dp-two";
  const std::string common = "--set model.bev_layers=0 --set train.max_steps=4";
  const auto two_ranks = [&](const fs::path& run, const std::string& extra, const std::string& rendezvous) {
    const std::string rank = train(run, extra + " --set train.batch_size=1 --world-size 2 --dist-timeout 60 --rendezvous-file " +
                                            (*tmp_ / rendezvous).string() + " --rank ");
    return run_command("sh -c '" + rank + "0 & first=$!; " + rank + "1; second=$?; wait $first; exit $(( $? | second ))'");
  };
  auto r = run_command(train(one, common));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = two_ranks(two, common, "dp-rendezvous");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto a = train::JsonlLog::read(one / "log.jsonl"), b = train::JsonlLog::read(two / "log.jsonl");
  ASSERT_EQ(a.size(), 4u);
  ASSERT_EQ(b.size(), 4u);
  const auto loss = [](const nlohmann::json& line) { return line["loss"].get<double>(); };
  EXPECT_NEAR(loss(b[0]), loss(a[0]), 1e-4 * loss(a[0]));  // float32 sums over the heat maps in another order: 1.6e-5 measured
  EXPECT_NEAR(b[0]["grad_norm"].get<double>(), a[0]["grad_norm"].get<double>(), 1e-4 * a[0]["grad_norm"].get<double>());
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_NEAR(loss(b[i]), loss(a[i]), 2e-3 * loss(a[i])) << "step " << i + 1;
    EXPECT_EQ(b[i]["frames"].get<int>(), 1);  // rank 0's own share
    EXPECT_EQ(a[i]["frames"].get<int>(), 2);
  }

  at::manual_seed(12);
  MinkUNet backbone(MinkUNetConfig::tiny());
  const fs::path ckpt = *tmp_ / "dp-backbone.pt", frozen = *tmp_ / "dp-frozen";
  save_checkpoint(*backbone, ckpt);
  r = two_ranks(frozen, common + " --pretrained " + ckpt.string() + " --set train.warmup_steps=4", "dp-rendezvous-frozen");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  DetectionModel trained = load_detection_model(frozen / "model.pt");
  const auto tp = trained->backbone()->named_parameters(), sp = backbone->named_parameters();
  for (const auto& item : sp) EXPECT_TRUE(at::equal(item.value(), tp[item.key()])) << item.key();
}

TEST_F(DetectCli, BadInput) {
  // Usage: no sub-command, unknown key, missing dataset.
  EXPECT_EQ(run_command(tool("psa-detect")).exit_code, 2);
  EXPECT_EQ(run_command(train(*tmp_ / "bad-key", "--set train.lrr=1")).exit_code, 2);
  EXPECT_EQ(run_command(tool("psa-detect") + " train --out " + (*tmp_ / "x").string()).exit_code, 2);
  // A split whose frame has no label file: exit 1 naming the frame.
  const fs::path copy = *tmp_ / "nolabels";
  fs::create_directories(copy);
  fs::copy(split(), copy, fs::copy_options::recursive);
  fs::remove(copy / "label_2" / "000002.txt");
  auto r = run_command(tool("psa-detect") + " train -q --dataset " + copy.string() + " --out " + (*tmp_ / "nl").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("000002"), std::string::npos) << r.err;
  // Prediction needs no labels, but a model file that is not one is exit 1 naming it.
  write_file_atomic(*tmp_ / "junk.pt", "not a model");
  r = run_command(tool("psa-detect") + " predict -q --model " + (*tmp_ / "junk.pt").string() + " --dataset " + copy.string() + " --out " +
                  (*tmp_ / "p2").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("junk.pt"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace psa::trainer::det
