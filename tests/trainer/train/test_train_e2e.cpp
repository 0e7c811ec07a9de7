// psa-train end to end on a tiny synthetic dataset (psa-synth -> psa-cluster -> psa-fitboxes in a temp folder):
// the losses of a tiny model fall, 2N steps equal N steps + --resume + N steps bit for bit, bad input fails with
// the right exit code and message, and psa-plot-log draws the log.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <string>

#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::train {
namespace {

// Small everything: 4 frames, tiny backbone, small views and queue, no prefetch threads to keep 2 cores free.
const char* kTinyConfig = R"(method: psa-sc
backbone: tiny
model:
  queue_size: 256
  moco_momentum: 0.99
data:
  max_voxels: 3000
optim:
  lr: 0.12
  batch_size: 2
  max_steps: 6
run:
  workers: 1
  threads: 1
  checkpoint_every: 2
  keep_checkpoints: 2
)";

class TrainEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tmp_ = std::make_unique<test::TempDir>();
    const auto run = [](const std::string& command) {
      const auto r = test::run_command(command);
      ASSERT_EQ(r.exit_code, 0) << command << "\n" << r.err;
    };
    run(test::tool("psa-synth") + " --out " + (*tmp_ / "synth").string() + " --sequences 1 --frames 4 --sensor v32 --seed 3 -q");
    run(test::tool("psa-cluster") + " " + (*tmp_ / "synth").string() + " --out " + (*tmp_ / "clusters").string() + " -q");
    run(test::tool("psa-fitboxes") + " " + (*tmp_ / "synth").string() + " --clusters " + (*tmp_ / "clusters").string() + " --out " +
        (*tmp_ / "boxes").string() + " -q");
    test::write_bytes(*tmp_ / "tiny.yaml", kTinyConfig);
  }
  static void TearDownTestSuite() { tmp_.reset(); }

  // psa-train on the tiny dataset with the tiny config and `extra` arguments.
  static test::CommandResult train(const fs::path& out, const std::string& extra, const fs::path& dataset = {}) {
    const fs::path data = dataset.empty() ? *tmp_ / "synth" : dataset;
    return test::run_command(test::tool("psa-train") + " -q --config " + (*tmp_ / "tiny.yaml").string() + " --dataset " + data.string() +
                             " --clusters " + (*tmp_ / "clusters").string() + " --boxes " + (*tmp_ / "boxes").string() + " --out " +
                             out.string() + " " + extra);
  }

  static std::unique_ptr<test::TempDir> tmp_;
};
std::unique_ptr<test::TempDir> TrainEndToEnd::tmp_;

void expect_same_weights(const fs::path& a, const fs::path& b) {
  MinkUNet x = load_minkunet(a), y = load_minkunet(b);
  const auto px = x->named_parameters(), py = y->named_parameters();
  ASSERT_EQ(px.size(), py.size());
  for (const auto& item : px) EXPECT_TRUE(at::equal(item.value(), py[item.key()])) << item.key();
  const auto bx = x->named_buffers(), by = y->named_buffers();
  for (const auto& item : bx) EXPECT_TRUE(at::equal(item.value(), by[item.key()])) << item.key();
}

TEST_F(TrainEndToEnd, LossesFallOnATinyModel) {
  const fs::path out = *tmp_ / "run-falls";
  const auto r = train(out, "--set optim.max_steps=24 --set run.checkpoint_every=0");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto records = JsonlLog::read(out / "log.jsonl");
  ASSERT_EQ(records.size(), 24u);
  // Step 1 scores against the queue's random initial keys (near-zero InfoNCE); from step 2 on the queue holds real
  // keys, so the total is compared from there. Measured (seed 3): box 6.9 -> 5.1, total 8.7 -> 7.3.
  const auto mean = [&](const char* key, std::size_t begin, std::size_t end) {
    double sum = 0;
    for (std::size_t i = begin; i < end; ++i) sum += records[i][key].get<double>();
    return sum / static_cast<double>(end - begin);
  };
  EXPECT_LT(mean("loss_box", 18, 24), 0.85 * mean("loss_box", 0, 6));
  EXPECT_LT(mean("loss", 18, 24), 0.92 * mean("loss", 1, 7));
  for (const char* key : {"lr", "loss_contrastive", "loss_box", "grad_norm", "ms_data", "ms_forward", "ms_backward", "ms_step",
                          "voxels_query", "voxels_key", "clusters", "cos_positive", "cos_negative", "queue_cosine", "queue_rank"})
    EXPECT_TRUE(records.back().contains(key)) << key;
  // The similarity diagnostics are cosines and a rank within the embedding width.
  for (const auto& record : records) {
    EXPECT_GE(record["cos_positive"].get<double>(), -1.0);
    EXPECT_LE(record["cos_positive"].get<double>(), 1.0);
    EXPECT_GE(record["cos_negative"].get<double>(), -1.0);
    EXPECT_LE(record["cos_negative"].get<double>(), 1.0);
    EXPECT_GE(record["queue_rank"].get<double>(), 1.0);
    EXPECT_LE(record["queue_rank"].get<double>(), 128.0 + 1e-6);
  }
  EXPECT_GT(records.front()["lr"].get<double>(), records.back()["lr"].get<double>());
  EXPECT_TRUE(fs::exists(out / "backbone.pt"));
  EXPECT_TRUE(fs::exists(out / "config.yaml"));
  EXPECT_EQ(read_checkpoint_config(out / "backbone.pt"), MinkUNetConfig::tiny(4));

  // The plot tool draws the log.
  const auto plot = test::run_command(test::tool("psa-plot-log") + " " + (out / "log.jsonl").string() + " -q");
  ASSERT_EQ(plot.exit_code, 0) << plot.err;
  for (const char* png : {"loss.png", "lr.png", "timing.png"}) {
    ASSERT_TRUE(fs::exists(out / png)) << png;
    EXPECT_EQ(test::read_bytes(out / png).substr(1, 3), "PNG");
  }
  const auto bad_key = test::run_command(test::tool("psa-plot-log") + " " + (out / "log.jsonl").string() + " --keys loss,nope");
  EXPECT_EQ(bad_key.exit_code, 2);
  EXPECT_NE(bad_key.err.find("loss_box"), std::string::npos) << bad_key.err;
}

TEST_F(TrainEndToEnd, ResumeContinuesBitForBit) {
  const fs::path whole = *tmp_ / "run-whole", split = *tmp_ / "run-split";
  auto r = train(whole, "");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = train(split, "--stop-after 3");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(split / "backbone.pt"));
  EXPECT_TRUE(fs::exists(split / "checkpoints" / "last.ckpt"));
  r = train(split, "--resume");
  ASSERT_EQ(r.exit_code, 0) << r.err;

  const auto a = JsonlLog::read(whole / "log.jsonl"), b = JsonlLog::read(split / "log.jsonl");
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(b.size(), 6u) << "the resumed log must hold every step once";
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(b[i]["step"], a[i]["step"]);
    EXPECT_EQ(b[i]["lr"].get<double>(), a[i]["lr"].get<double>()) << "step " << i + 1 << ": the schedule restarted";
    EXPECT_EQ(b[i]["loss"].get<double>(), a[i]["loss"].get<double>()) << "step " << i + 1;
    EXPECT_EQ(b[i]["grad_norm"].get<double>(), a[i]["grad_norm"].get<double>()) << "step " << i + 1;
  }
  expect_same_weights(whole / "backbone.pt", split / "backbone.pt");
  // keep_checkpoints 2: steps 4 and 6 remain beside last.
  EXPECT_TRUE(fs::exists(split / "checkpoints" / "step-00000006.ckpt"));
  EXPECT_TRUE(fs::exists(split / "checkpoints" / "step-00000004.ckpt"));
  EXPECT_FALSE(fs::exists(split / "checkpoints" / "step-00000002.ckpt"));

  // Resuming a finished run does nothing more; resuming under another configuration is refused with the key.
  r = train(split, "--resume");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(JsonlLog::read(split / "log.jsonl").size(), 6u);
  r = train(split, "--resume --set optim.lr=0.5");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("optim.lr: 0.12 -> 0.5"), std::string::npos) << r.err;
  // A new run into an existing folder is refused.
  r = train(whole, "");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
}

// Trainable weights only: batch-norm running statistics move even at learning rate 0.
void expect_same_parameters(const fs::path& a, const fs::path& b) {
  MinkUNet x = load_minkunet(a), y = load_minkunet(b);
  const auto px = x->named_parameters(), py = y->named_parameters();
  ASSERT_EQ(px.size(), py.size());
  for (const auto& item : px) EXPECT_TRUE(at::equal(item.value(), py[item.key()])) << item.key();
}

TEST_F(TrainEndToEnd, WarmStartFromAnotherRun) {
  const fs::path source = *tmp_ / "run-source", frozen = *tmp_ / "run-frozen";
  auto r = train(source, "");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // A run folder names its newest checkpoint; at learning rate 0 the exported weights are the source's.
  const std::string frozen_args = "--init-from " + source.string() + " --set optim.lr=0 --set model.moco_momentum=1 --set optim.max_steps=2";
  r = train(frozen, frozen_args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  expect_same_parameters(source / "backbone.pt", frozen / "backbone.pt");
  const auto log = JsonlLog::read(frozen / "log.jsonl");
  ASSERT_EQ(log.size(), 2u);
  EXPECT_EQ(log.front()["step"], 1);  // a fresh schedule, not the source's step 7
  EXPECT_EQ(log.front()["lr"].get<double>(), 0.0);
  // The same run from a random init differs: the weights did come from the source.
  const fs::path cold = *tmp_ / "run-cold";
  r = train(cold, "--set optim.lr=0 --set optim.max_steps=1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  MinkUNet a = load_minkunet(source / "backbone.pt"), b = load_minkunet(cold / "backbone.pt");
  EXPECT_FALSE(at::equal(a->parameters().front(), b->parameters().front()));

  // A step file works as well, and init_from is part of the run's identity: another source refuses --resume.
  const fs::path from_step = *tmp_ / "run-from-step";
  r = train(from_step, "--init-from " + (source / "checkpoints" / "step-00000004.ckpt").string() + " --set optim.max_steps=2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = train(from_step, "--resume --init-from " + source.string() + " --set optim.max_steps=2");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("run.init_from"), std::string::npos) << r.err;

  // Bad sources: missing path, a folder without checkpoints, a checkpoint of another model shape.
  r = train(*tmp_ / "run-init-missing", "--init-from " + (*tmp_ / "nope.ckpt").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nope.ckpt does not exist"), std::string::npos) << r.err;
  fs::create_directories(*tmp_ / "no-checkpoints");
  r = train(*tmp_ / "run-init-empty", "--init-from " + (*tmp_ / "no-checkpoints").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("holds no checkpoint"), std::string::npos) << r.err;
  r = train(*tmp_ / "run-init-shape", "--init-from " + source.string() + " --set model.queue_size=128");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("does not fit"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("last.ckpt"), std::string::npos) << "the error should name the file: " << r.err;
}

TEST_F(TrainEndToEnd, BadInput) {
  // Unknown key: usage error listing the valid keys (before any data is read).
  auto r = train(*tmp_ / "run-bad-key", "--set optim.lrr=0.1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("optim.lr,"), std::string::npos) << r.err;
  // CUDA on a machine without it.
  r = train(*tmp_ / "run-cuda", "--device cuda");
  if (r.exit_code != 0) {
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_NE(r.err.find("CUDA"), std::string::npos) << r.err;
  }
  // Empty dataset.
  fs::create_directories(*tmp_ / "empty");
  r = train(*tmp_ / "run-empty", "", *tmp_ / "empty");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("error"), std::string::npos) << r.err;
  // A missing cluster cache names the frame; --skip-bad trains on the rest and counts it.
  const fs::path clusters = *tmp_ / "clusters";
  fs::path removed;
  for (const auto& entry : fs::recursive_directory_iterator(clusters))
    if (entry.path().extension() == ".clu") {
      removed = entry.path();
      break;
    }
  ASSERT_FALSE(removed.empty());
  const std::string saved = test::read_bytes(removed);
  fs::remove(removed);
  r = train(*tmp_ / "run-missing", "");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("00/"), std::string::npos) << "the error should name the frame: " << r.err;
  r = train(*tmp_ / "run-skip", "--skip-bad --set optim.max_steps=1");
  test::write_bytes(removed, saved);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(*tmp_ / "run-skip" / "backbone.pt"));
  // A frame changed after clustering makes its caches stale: the error names the frame.
  fs::path frame_file;
  for (const auto& entry : fs::recursive_directory_iterator(*tmp_ / "synth"))
    if (entry.path().extension() == ".bin" && entry.path().parent_path().filename() == "velodyne") {
      frame_file = entry.path();
      break;
    }
  ASSERT_FALSE(frame_file.empty());
  const std::string frame_bytes = test::read_bytes(frame_file);
  test::write_bytes(frame_file, frame_bytes + std::string(16, '\0'));  // one more point
  r = train(*tmp_ / "run-stale", "--set optim.max_steps=2 --set run.workers=0");
  test::write_bytes(frame_file, frame_bytes);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("00/"), std::string::npos) << "the error should name the frame: " << r.err;
  // --help-params lists every key with its value.
  r = test::run_command(test::tool("psa-train") + " --help-params --set backbone=tiny");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("optim.lr: 0.12"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("beam."), std::string::npos) << r.out;
  // Missing required options.
  r = test::run_command(test::tool("psa-train") + " --out " + (*tmp_ / "run-no-data").string());
  EXPECT_EQ(r.exit_code, 2);
}

}  // namespace
}  // namespace psa::trainer::train
