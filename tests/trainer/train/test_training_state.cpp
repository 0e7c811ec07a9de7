// The training-state checkpoint: an interrupted toy run restored into fresh objects continues bit for bit
// (weights, buffers, momentum, generator), the info round-trips, and bad files fail with the file named.
#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/optim/sgd.h>

#include <memory>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/train/sgd.hpp"
#include "psa/trainer/train/training_state.hpp"
#include "test_support.hpp"

namespace psa::trainer::train {
namespace {

struct ToyImpl : torch::nn::Module {
  explicit ToyImpl(int out = 2) {
    linear = register_module("linear", torch::nn::Linear(3, out));
    seen = register_buffer("seen", at::zeros({1}, at::kLong));
  }
  torch::nn::Linear linear{nullptr};
  at::Tensor seen;
};
TORCH_MODULE(Toy);

// Steps that draw from the global generator (like dropout and augmentation-free noise) and update a buffer.
void train(Toy& model, torch::optim::SGD& sgd, int steps) {
  for (int i = 0; i < steps; ++i) {
    sgd.zero_grad();
    const at::Tensor x = at::rand({4, 3});
    model->linear->forward(x).pow(2).sum().backward();
    sgd.step();
    model->seen += 1;
  }
}

TEST(TrainingState, RestoredRunContinuesBitForBit) {
  at::manual_seed(7);
  Toy reference;
  auto reference_sgd = make_sgd(reference->parameters(), {});
  train(reference, *reference_sgd, 6);

  at::manual_seed(7);
  Toy first;
  auto first_sgd = make_sgd(first->parameters(), {});
  train(first, *first_sgd, 3);
  TrainingStateInfo info;
  info.step = 3;
  info.epoch = 1;
  info.batch_in_epoch = 2;
  info.seed = 0xfedcba9876543210ull;  // high bit set: stored through int64
  info.config_hash = 0x8000000000000001ull;
  info.extra["method"] = "psa_sc";
  test::TempDir tmp;
  const auto file = tmp / "state.ckpt";
  write_file_atomic(file, serialize_training_state({{{"model", first.get()}}, first_sgd.get()}, info));

  at::manual_seed(99);  // different init and generator: everything must come from the file
  Toy second;
  auto second_sgd = make_sgd(second->parameters(), {});
  const TrainingStateInfo restored = restore_training_state(file, {{{"model", second.get()}}, second_sgd.get()});
  EXPECT_EQ(restored.step, 3);
  EXPECT_EQ(restored.epoch, 1);
  EXPECT_EQ(restored.batch_in_epoch, 2);
  EXPECT_EQ(restored.seed, info.seed);
  EXPECT_EQ(restored.config_hash, info.config_hash);
  EXPECT_EQ(restored.extra.at("method"), "psa_sc");
  EXPECT_EQ(read_training_state_info(file).step, 3);
  train(second, *second_sgd, 3);

  EXPECT_TRUE(at::equal(second->linear->weight, reference->linear->weight));
  EXPECT_TRUE(at::equal(second->linear->bias, reference->linear->bias));
  EXPECT_EQ(second->seen.item<std::int64_t>(), 6);  // buffers come back too; the inputs came from the restored generator
}

// The next at::rand({4}) of the global generator, without consuming it.
at::Tensor next_draw() {
  at::Generator generator = at::detail::getDefaultCPUGenerator();
  const at::Tensor state = generator.get_state();
  const at::Tensor draw = at::rand({4});
  generator.set_state(state);
  return draw;
}

TEST(TrainingState, WarmStartLeavesTheGeneratorsAlone) {
  at::manual_seed(7);
  Toy first;
  auto first_sgd = make_sgd(first->parameters(), {});
  train(first, *first_sgd, 2);
  test::TempDir tmp;
  const auto file = tmp / "state.ckpt";
  write_file_atomic(file, serialize_training_state({{{"model", first.get()}}, first_sgd.get()}, {}));

  at::manual_seed(99);
  Toy second;
  const at::Tensor expected_draw = next_draw();
  TrainingStateRefs model_only{{{"model", second.get()}}, nullptr};
  model_only.restore_generators = false;
  restore_training_state(file, model_only);
  EXPECT_TRUE(at::equal(second->linear->weight, first->linear->weight));  // the weights come from the file ...
  EXPECT_TRUE(at::equal(at::rand({4}), expected_draw));                 // ... the random stream stays this run's
  // With the default the generator is the file's: the next draw differs.
  const at::Tensor before = next_draw();
  restore_training_state(file, {{{"model", second.get()}}, nullptr});
  EXPECT_FALSE(at::equal(at::rand({4}), before));
}

TEST(TrainingState, IdenticalStatesGiveIdenticalBytes) {
  // Two runs of the same training hold their tensors at other addresses; torch's optimiser layout keyed the momentum
  // buffers by those addresses, so equal states serialised to different bytes.
  std::vector<std::string> bytes;
  std::vector<std::unique_ptr<Toy>> keep_alive;  // both alive at once: certainly at different addresses
  for (int run = 0; run < 2; ++run) {
    at::manual_seed(7);
    auto toy = std::make_unique<Toy>();
    auto sgd = make_sgd((*toy)->parameters(), {});
    train(*toy, *sgd, 3);
    TrainingStateInfo info;
    info.step = 3;
    at::manual_seed(1);  // the generator state is part of the file
    bytes.push_back(serialize_training_state({{{"model", toy->get()}}, sgd.get()}, info));
    keep_alive.push_back(std::move(toy));
  }
  EXPECT_TRUE(bytes[0] == bytes[1]) << "equal training states serialised to different bytes";
}

TEST(TrainingState, OptimiserOfAnotherShapeIsRefused) {
  at::manual_seed(7);
  Toy first;
  auto sgd = make_sgd(first->parameters(), {});
  train(first, *sgd, 1);
  test::TempDir tmp;
  write_file_atomic(tmp / "s.ckpt", serialize_training_state({{{"model", first.get()}}, sgd.get()}, {}));
  Toy second;
  auto fewer = make_sgd({second->linear->weight}, {});  // the bias left out of the optimiser
  try {
    restore_training_state(tmp / "s.ckpt", {{{"model", second.get()}}, fewer.get()});
    FAIL() << "an optimiser over other parameters was restored";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("2 parameters, the model 1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("s.ckpt"), std::string::npos) << e.what();
  }
}

TEST(TrainingState, WithoutMomentumRestoreTheRunDiverges) {
  // The test above must be able to fail: restoring weights but not the optimiser gives different weights.
  at::manual_seed(7);
  Toy reference;
  auto reference_sgd = make_sgd(reference->parameters(), {});
  train(reference, *reference_sgd, 6);
  at::manual_seed(7);
  Toy first;
  auto first_sgd = make_sgd(first->parameters(), {});
  train(first, *first_sgd, 3);
  test::TempDir tmp;
  write_file_atomic(tmp / "s.ckpt", serialize_training_state({{{"model", first.get()}}, nullptr}, {}));
  Toy second;
  auto second_sgd = make_sgd(second->parameters(), {});
  restore_training_state(tmp / "s.ckpt", {{{"model", second.get()}}, nullptr});
  train(second, *second_sgd, 3);
  EXPECT_FALSE(at::equal(second->linear->weight, reference->linear->weight));
}

TEST(TrainingState, BadFilesFailNamingTheFile) {
  test::TempDir tmp;
  Toy model;
  auto sgd = make_sgd(model->parameters(), {});
  const std::string bytes = serialize_training_state({{{"model", model.get()}}, sgd.get()}, {});
  const auto expect_error = [&](const std::filesystem::path& file, const TrainingStateRefs& refs, const std::string& fragment) {
    try {
      restore_training_state(file, refs);
      ADD_FAILURE() << "no error for " << file;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_EQ(e.context().file, file.string());
    }
  };
  test::write_bytes(tmp / "truncated.ckpt", bytes.substr(0, bytes.size() / 2));
  expect_error(tmp / "truncated.ckpt", {{{"model", model.get()}}, sgd.get()}, "truncated");
  test::write_bytes(tmp / "empty.ckpt", "");
  expect_error(tmp / "empty.ckpt", {{{"model", model.get()}}, sgd.get()}, "truncated");
  test::write_bytes(tmp / "good.ckpt", bytes);
  expect_error(tmp / "good.ckpt", {{{"other", model.get()}}, sgd.get()}, "no module 'other'");
  Toy wider(5);
  expect_error(tmp / "good.ckpt", {{{"model", wider.get()}}, nullptr}, "does not fit");
  EXPECT_THROW(read_training_state_info(tmp / "missing.ckpt"), Error);
  EXPECT_THROW(serialize_training_state({{{"a", model.get()}, {"a", model.get()}}, nullptr}, {}), Error);
}

}  // namespace
}  // namespace psa::trainer::train
