// psa-finetune and psa-eval end to end on a tiny synthetic dataset (psa-synth, nuScenes-like 32-beam sensor,
// 4 frames), with the tiny backbone and a few steps.
#include <gtest/gtest.h>

#include <ATen/ATen.h>
#include <ATen/core/grad_mode.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/learning_map.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/seg/confusion_matrix.hpp"
#include "psa/trainer/seg/label_split.hpp"
#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
namespace seg = psa::trainer::seg;
using psa::test::run_command;
using psa::test::tool;

namespace {

class SegCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new psa::test::TempDir();
    const auto r = run_command(tool("psa-synth") + " -q --out " + (dir_->path() / "data").string() +
                               " --sequences 1 --frames 4 --sensor nusc32 --seed 5");
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path data() { return dir_->path() / "data"; }
  static fs::path tmp(const std::string& name) { return dir_->path() / name; }

  // A tiny, fast, single-threaded fine-tuning command.
  static std::string finetune(const fs::path& out, const std::string& extra) {
    return tool("psa-finetune") + " -q --threads 1 --dataset " + data().string() + " --out " + out.string() +
           " --set model.variant=tiny --set train.batch_size=2 --set data.max_points=3000 --set train.checkpoint_every=1"
           " --set train.keep_checkpoints=5 --set train.lr=0.05 " + extra;
  }

  static psa::test::TempDir* dir_;
};
psa::test::TempDir* SegCli::dir_ = nullptr;

std::vector<std::uint32_t> read_u32(const fs::path& file) {
  const std::string bytes = psa::read_file(file);
  std::vector<std::uint32_t> v(bytes.size() / 4);
  std::memcpy(v.data(), bytes.data(), v.size() * 4);
  return v;
}

}  // namespace

TEST_F(SegCli, FinetuneThenEvaluate) {
  const fs::path run = tmp("run");
  auto r = run_command(finetune(run, "--pretrained none --labels-percent 50 --set train.max_steps=2"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"config.yaml", "label_split.txt", "log.jsonl", "model.pt", "checkpoints/last.ckpt"})
    EXPECT_TRUE(fs::exists(run / name)) << name;
  // 50 % = every 2nd frame of the sequence, from its first.
  EXPECT_EQ(seg::read_label_split_ids(run / "label_split.txt"), (std::vector<std::string>{"00/000000", "00/000002"}));
  std::ifstream log(run / "log.jsonl");
  std::vector<nlohmann::json> lines;
  for (std::string line; std::getline(log, line);) lines.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0]["step"], 1);
  EXPECT_EQ(lines[1]["step"], 2);
  EXPECT_NEAR(lines[0]["lr"].get<double>(), 0.05, 1e-12);  // cosine starts at the peak
  EXPECT_LT(lines[1]["lr"].get<double>(), 0.05);
  EXPECT_TRUE(std::isfinite(lines[1]["loss"].get<double>()));
  EXPECT_EQ(lines[0]["frames"], 2);
  const seg::SegModelConfig config = seg::read_seg_model_config(run / "model.pt");
  EXPECT_EQ(config.backbone, psa::trainer::MinkUNetConfig::tiny());
  EXPECT_EQ(config.num_classes, 20);
  EXPECT_EQ(config.dataset, "semantickitti");

  const fs::path eval = tmp("eval");
  r = run_command(tool("psa-eval") + " -q --threads 1 --model " + (run / "model.pt").string() + " --dataset " + data().string() +
                  " --split all --out " + eval.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("mIoU"), std::string::npos) << r.out;
  const nlohmann::json metrics = nlohmann::json::parse(psa::read_file(eval / "metrics.json"));
  EXPECT_EQ(metrics["frames"], 4);
  EXPECT_EQ(metrics["classes"].size(), 20u);

  // Recompute the confusion matrix from the written .label files and the ground truth: it must match metrics.json.
  const auto& map = psa::data::learning_map("semantickitti");
  seg::ConfusionMatrix recomputed(20, 0);
  for (const psa::data::FrameRef& ref : psa::data::discover_frames(data())) {
    const psa::data::Frame frame = psa::data::read_frame(ref);
    const fs::path pred_file = eval / "sequences" / "00" / "predictions" / (ref.id.substr(3) + ".label");
    ASSERT_TRUE(fs::exists(pred_file)) << pred_file;
    const std::vector<std::uint32_t> pred = read_u32(pred_file);
    ASSERT_EQ(pred.size(), frame.cloud.size());
    std::vector<std::uint16_t> pred_ids;
    for (std::uint32_t v : pred) {
      EXPECT_EQ(v >> 16, 0u);
      ASSERT_TRUE(map.knows(v & 0xFFFF)) << v;
      pred_ids.push_back(map.map(v & 0xFFFF));
    }
    recomputed.add(map.map_all(frame.labels->semantic), pred_ids);
  }
  EXPECT_EQ(metrics["points"].get<std::uint64_t>(), recomputed.total());
  EXPECT_GT(recomputed.total(), 10000u);
  EXPECT_NEAR(metrics["miou"].get<double>(), recomputed.mean_iou(), 1e-12);
  for (int g = 0; g < 20; ++g)
    for (int p = 0; p < 20; ++p) EXPECT_EQ(metrics["matrix"][g][p].get<std::uint64_t>(), recomputed.count(g, p));
  EXPECT_TRUE(fs::exists(eval / "confusion.txt"));

  // The folder holds a run: a new run there is refused (usage error), and the val split of this dataset is empty.
  r = run_command(finetune(run, "--pretrained none --labels-percent 50 --set train.max_steps=2"));
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = run_command(tool("psa-eval") + " -q --model " + (run / "model.pt").string() + " --dataset " + data().string() + " --out " +
                  tmp("eval_val").string());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("split"), std::string::npos) << r.err;
}

// Killing a run after step 1 and resuming gives the same model as the uninterrupted run.
TEST_F(SegCli, ResumeContinuesExactly) {
  const fs::path full = tmp("full"), cut = tmp("cut");
  const std::string args = "--pretrained none --labels-percent 50 --set train.max_steps=3 --set train.seed=4";
  auto r = run_command(finetune(full, args));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  fs::copy(full, cut, fs::copy_options::recursive);
  // Keep only the oldest step checkpoint, as if the process had died right after writing it.
  fs::remove(cut / "model.pt");
  fs::remove(cut / "checkpoints" / "last.ckpt");
  std::vector<fs::path> steps;
  for (const auto& e : fs::directory_iterator(cut / "checkpoints")) steps.push_back(e.path());
  ASSERT_EQ(steps.size(), 3u);
  std::sort(steps.begin(), steps.end());
  fs::remove(steps[1]);
  fs::remove(steps[2]);
  r = run_command(finetune(cut, args + " --resume"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream log(cut / "log.jsonl");
  int lines = 0;
  for (std::string line; std::getline(log, line);) EXPECT_EQ(nlohmann::json::parse(line)["step"], ++lines);
  EXPECT_EQ(lines, 3);
  seg::SegModel a = seg::load_seg_model(full / "model.pt"), b = seg::load_seg_model(cut / "model.pt");
  const auto pb = b->named_parameters();
  for (const auto& item : a->named_parameters())
    EXPECT_TRUE(at::allclose(item.value(), *pb.find(item.key()), 1e-5, 1e-6)) << item.key();
  // A resume under another configuration is refused.
  r = run_command(finetune(cut, "--pretrained none --labels-percent 50 --set train.max_steps=4 --resume"));
  EXPECT_EQ(r.exit_code, 2) << r.err;
}

TEST_F(SegCli, PretrainedBackboneDecidesTheVariant) {
  at::manual_seed(9);
  psa::trainer::MinkUNet backbone(psa::trainer::MinkUNetConfig::tiny());
  psa::trainer::save_checkpoint(*backbone, tmp("backbone.pt"));
  const fs::path run = tmp("pretrained_run");
  // model.variant=reference is ignored: the checkpoint's tiny configuration wins.
  auto r = run_command(finetune(run, "--pretrained " + tmp("backbone.pt").string() +
                                         " --labels-percent 100 --set train.max_steps=1 --set model.variant=reference"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(seg::read_seg_model_config(run / "model.pt").backbone, psa::trainer::MinkUNetConfig::tiny());
  EXPECT_NE(psa::read_file(run / "config.yaml").find("backbone.pt"), std::string::npos);

  psa::write_file_atomic(tmp("garbage.pt"), std::string("not a checkpoint"));
  r = run_command(finetune(tmp("garbage_run"), "--pretrained " + tmp("garbage.pt").string() + " --set train.max_steps=1"));
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("garbage.pt"), std::string::npos) << r.err;
}

TEST_F(SegCli, UsageErrors) {
  EXPECT_EQ(run_command(finetune(tmp("u1"), "--pretrained none --labels-percent 0")).exit_code, 2);
  EXPECT_EQ(run_command(finetune(tmp("u3"), "--pretrained none --device tpu")).exit_code, 2);
  EXPECT_FALSE(fs::exists(tmp("u1") / "config.yaml"));
  EXPECT_EQ(run_command(tool("psa-eval") + " -q --model " + tmp("missing.pt").string() + " --dataset " + data().string() +
                        " --split all --out " + tmp("e1").string())
                .exit_code,
            1);
}

// psa-probe: a random-init and a checkpointed backbone, determinism, and the errors.
TEST_F(SegCli, LinearProbeEndToEnd) {
  const std::string common_args = " -q --threads 1 --train " + data().string() + " --test " + data().string() +
                                  " --epochs 4 --max-train-voxels 2000 --batch 512";
  const fs::path a = tmp("probe_a"), b = tmp("probe_b");
  auto r = run_command(tool("psa-probe") + " --backbone none --variant tiny --init-seed 3 --out " + a.string() + common_args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json m = nlohmann::json::parse(psa::read_file(a / "metrics.json"));
  EXPECT_EQ(m["train_frames"], 4);
  EXPECT_EQ(m["test_frames"], 4);
  EXPECT_EQ(m["train_voxels"].get<std::int64_t>() <= 4 * 2000, true);
  EXPECT_GT(m["train_voxels"].get<std::int64_t>(), 1000);
  EXPECT_EQ(m["epoch_loss"].size(), 4u);
  EXPECT_EQ(m["norm"], "frame");
  EXPECT_NE(m["backbone"].get<std::string>().find("random init (tiny, seed 3)"), std::string::npos);
  std::uint64_t points = 0, labelled = 0;
  for (const psa::data::FrameRef& ref : psa::data::discover_frames(data())) {
    const psa::data::Frame frame = psa::data::read_frame(ref);
    points += frame.cloud.size();
    for (std::uint16_t id : seg::training_labels(frame, psa::data::learning_map("semantickitti"))) labelled += id != 0;
  }
  EXPECT_EQ(m["test_points"].get<std::uint64_t>(), points);
  EXPECT_EQ(m["points"].get<std::uint64_t>(), labelled) << "the confusion matrix counts every labelled test point";
  const double miou = m["miou"].get<double>();
  EXPECT_TRUE(miou >= 0 && miou <= 1) << miou;
  EXPECT_NE(psa::read_file(a / "confusion.txt").find("mIoU"), std::string::npos);

  // Same arguments, same numbers (the seconds aside).
  r = run_command(tool("psa-probe") + " --backbone none --variant tiny --init-seed 3 --out " + b.string() + common_args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json m2 = nlohmann::json::parse(psa::read_file(b / "metrics.json"));
  EXPECT_EQ(m2["matrix"], m["matrix"]);
  EXPECT_EQ(m2["epoch_loss"], m["epoch_loss"]);

  // A checkpoint; its stored (eval) statistics on request.
  at::manual_seed(4);
  psa::trainer::MinkUNet backbone(psa::trainer::MinkUNetConfig::tiny());
  psa::trainer::save_checkpoint(*backbone, tmp("probe_backbone.pt"));
  r = run_command(tool("psa-probe") + " --backbone " + tmp("probe_backbone.pt").string() + " --norm stored --out " +
                  tmp("probe_c").string() + common_args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json m3 = nlohmann::json::parse(psa::read_file(tmp("probe_c") / "metrics.json"));
  EXPECT_NE(m3["backbone"].get<std::string>().find("probe_backbone.pt"), std::string::npos);
  EXPECT_EQ(m3["norm"], "stored");

  // The backbone of a fine-tuned segmentation model.
  r = run_command(finetune(tmp("probe_ft"), "--pretrained none --labels-percent 100 --set train.max_steps=1"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_command(tool("psa-probe") + " --backbone " + (tmp("probe_ft") / "model.pt").string() + " --out " + tmp("probe_h").string() + common_args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(nlohmann::json::parse(psa::read_file(tmp("probe_h") / "metrics.json"))["backbone"].get<std::string>().find("model.pt"),
            std::string::npos);

  psa::write_file_atomic(tmp("probe_garbage.pt"), std::string("not a checkpoint"));
  r = run_command(tool("psa-probe") + " --backbone " + tmp("probe_garbage.pt").string() + " --out " + tmp("probe_d").string() + common_args);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("probe_garbage.pt"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp("probe_d") / "metrics.json"));
  r = run_command(tool("psa-probe") + " --backbone none --out " + tmp("probe_e").string() + common_args + " --epochs 0");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  r = run_command(tool("psa-probe") + " -q --backbone none --train " + tmp("no_such_dataset").string() + " --test " + data().string() +
                  " --out " + tmp("probe_f").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("no_such_dataset"), std::string::npos) << r.err;
  r = run_command(tool("psa-probe") + " --backbone none --variant huge --out " + tmp("probe_g").string() + common_args);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("huge"), std::string::npos) << r.err;
}
