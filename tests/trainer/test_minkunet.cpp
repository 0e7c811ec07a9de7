// MinkUNet: the reference parameter count, forward/backward of a small variant (batch independence, both
// compute paths, edge-case inputs) and checkpoint save/load.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/serialize/archive.h>

#include <fstream>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/minkunet.hpp"
#include "test_support.hpp"
#include "trainer_test_util.hpp"

namespace psa::trainer {
namespace {

// A small scene: two frames of random voxels with 4 features.
VoxelBatch small_batch(std::uint64_t seed, int frames = 2) {
  static std::vector<Voxelization> storage;
  storage.clear();
  std::mt19937 rng(static_cast<std::uint32_t>(seed));
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  for (int f = 0; f < frames; ++f) {
    PointCloud c;
    for (int i = 0; i < 600; ++i) c.push_back(u(rng), u(rng), 0.5f * u(rng), u(rng));
    storage.push_back(voxelize(c, VoxelizeParams{}));
  }
  std::vector<const Voxelization*> ptrs;
  for (const auto& v : storage) ptrs.push_back(&v);
  return make_voxel_batch(ptrs, at::TensorOptions().dtype(at::kFloat));
}

TEST(MinkUNet, ReferenceHas21_72MParameters) {
  const MinkUNet net(MinkUNetConfig::reference(4));
  EXPECT_EQ(net->parameter_count(), 21721472);  // 21.72 M, digest §1.5
  EXPECT_EQ(net->output_channels(), 96);
  // Only the stem's first weight depends on the input channels: 27 * widths[0] per channel.
  EXPECT_EQ(MinkUNet(MinkUNetConfig::tiny(3))->parameter_count(), MinkUNet(MinkUNetConfig::tiny(4))->parameter_count() - 27 * 8);
  // Every conv is followed by a BN: one weight per conv, gamma and beta per BN, and two running statistics.
  EXPECT_EQ(net->named_buffers().size() * 3, net->named_parameters().size() * 2);
}

TEST(MinkUNet, NamedVariants) {
  for (const std::string& name : minkunet_variant_names()) EXPECT_NO_THROW(minkunet_variant(name).validate()) << name;
  EXPECT_EQ(minkunet_variant("cpu"), MinkUNetConfig::cpu());
  EXPECT_EQ(minkunet_variant("minkunet14", 3).in_channels, 3);
  const MinkUNet cpu(MinkUNetConfig::cpu());
  EXPECT_EQ(cpu->output_channels(), 48);
  // Half of minkunet14's widths: about a quarter of its parameters.
  const double ratio = static_cast<double>(cpu->parameter_count()) / static_cast<double>(MinkUNet(MinkUNetConfig::minkunet14())->parameter_count());
  EXPECT_GT(ratio, 0.2);
  EXPECT_LT(ratio, 0.3);
  try {
    (void)minkunet_variant("huge");
    FAIL() << "expected a usage error";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("reference, minkunet14, cpu, tiny"), std::string::npos) << e.what();
  }
}

TEST(MinkUNet, ConfigValidation) {
  MinkUNetConfig c = MinkUNetConfig::tiny();
  c.widths.pop_back();
  EXPECT_THROW(MinkUNet{c}, UsageError);
  c = MinkUNetConfig::tiny();
  c.blocks[3] = 0;
  EXPECT_THROW(MinkUNet{c}, UsageError);
  c = MinkUNetConfig::tiny();
  c.in_channels = 0;
  EXPECT_THROW(MinkUNet{c}, UsageError);
}

TEST(MinkUNet, TinyForwardBackwardReachesEveryParameter) {
  at::manual_seed(1);
  MinkUNet net(MinkUNetConfig::tiny());
  net->train();
  const VoxelBatch batch = small_batch(2);
  const SparseTensor out = net->forward(batch.tensor);
  EXPECT_EQ(out.rows(), batch.tensor.rows());
  EXPECT_EQ(out.channels(), net->output_channels());
  EXPECT_EQ(out.stride(), 1);
  EXPECT_TRUE(at::isfinite(out.features()).all().item<bool>());
  out.features().square().mean().backward();
  for (const auto& p : net->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_TRUE(at::isfinite(p.value().grad()).all().item<bool>()) << p.key();
    EXPECT_GT(p.value().grad().abs().sum().item<double>(), 0.0) << p.key();
  }
  // Five levels were built and every map came from the cache after its first use.
  EXPECT_TRUE(batch.tensor.manager()->has_stride(16));
  EXPECT_EQ(batch.tensor.manager()->kernel_maps_built(), 5 /*3^3*/ + 4 /*2^3*/ + 4 /*1^3 shortcuts*/);
}

TEST(MinkUNet, FramesOfABatchAreIndependentInEvalMode) {
  at::manual_seed(2);
  MinkUNet net(MinkUNetConfig::tiny());
  net->to(at::kDouble);
  net->eval();
  const VoxelBatch both = small_batch(5, 2);
  at::NoGradGuard no_grad;
  const at::Tensor together = net->forward(both.tensor.with_features(both.tensor.features().to(at::kDouble))).features();
  for (int f = 0; f < 2; ++f) {
    const std::int64_t b = both.row_offsets[static_cast<std::size_t>(f)], e = both.row_offsets[static_cast<std::size_t>(f + 1)];
    const at::Tensor coords = both.tensor.coordinates().slice(0, b, e).clone();
    coords.select(1, 0).fill_(0);
    const SparseTensor alone(coords, both.tensor.features().slice(0, b, e).to(at::kDouble));
    EXPECT_LE(test_util::max_abs_diff(net->forward(alone).features(), together.slice(0, b, e)), 1e-9) << "frame " << f;
  }
}

TEST(MinkUNet, CpuKernelsAndTensorOpsAgree) {
  at::manual_seed(3);
  MinkUNet net(MinkUNetConfig::tiny());
  net->to(at::kDouble);
  const VoxelBatch batch = small_batch(7, 1);
  const at::Tensor x = batch.tensor.features().to(at::kDouble);
  at::Tensor outputs[2], grads[2];
  const ComputeBackend backends[2] = {ComputeBackend::cpu_kernels, ComputeBackend::tensor_ops};
  for (int i = 0; i < 2; ++i) {
    net->zero_grad();
    const SparseTensor in(batch.tensor.coordinates(), x, EngineOptions{KernelMapMethod::automatic, backends[i]});
    outputs[i] = net->forward(in).features();
    outputs[i].sum().backward();
    grads[i] = net->named_parameters()["up4_block1.conv1.conv.weight"].grad().clone();
  }
  EXPECT_LE(test_util::max_abs_diff(outputs[0], outputs[1]), 1e-9);
  EXPECT_LE(test_util::max_abs_diff(grads[0], grads[1]), 1e-9);
}

TEST(MinkUNet, EmptyAndSingleVoxelInputs) {
  MinkUNet net(MinkUNetConfig::tiny());
  const SparseTensor empty(at::zeros({0, 4}, at::kInt), at::zeros({0, 4}));
  EXPECT_EQ(net->forward(empty).rows(), 0);
  const SparseTensor one(at::tensor({0, 12, -30, 2}, at::kInt).view({1, 4}), at::randn({1, 4}));
  const SparseTensor out = net->forward(one);
  EXPECT_EQ(out.rows(), 1);
  EXPECT_TRUE(at::isfinite(out.features()).all().item<bool>());
  EXPECT_THROW(net->forward(SparseTensor(one.coordinates(), at::randn({1, 3}))), Error);
}

TEST(Checkpoint, RoundTripRestoresWeightsAndRunningStats) {
  test::TempDir dir;
  at::manual_seed(4);
  MinkUNet net(MinkUNetConfig::tiny());
  net->train();
  const VoxelBatch batch = small_batch(9);
  (void)net->forward(batch.tensor);  // moves the BN running statistics away from their initial values
  net->eval();
  const at::Tensor expected = net->forward(batch.tensor).features().detach();
  save_checkpoint(*net, dir / "sub" / "tiny.pt");

  MinkUNet fresh(MinkUNetConfig::tiny());
  fresh->eval();
  EXPECT_GT(test_util::max_abs_diff(fresh->forward(batch.tensor).features().detach(), expected), 1e-3);
  load_checkpoint(*fresh, dir / "sub" / "tiny.pt");
  EXPECT_LE(test_util::max_abs_diff(fresh->forward(batch.tensor).features().detach(), expected), 0.0);
  for (const auto& p : fresh->parameters()) EXPECT_TRUE(p.requires_grad());  // ready for fine-tuning

  MinkUNet rebuilt = load_minkunet(dir / "sub" / "tiny.pt");
  EXPECT_EQ(rebuilt->config(), MinkUNetConfig::tiny());
  EXPECT_EQ(read_checkpoint_config(dir / "sub" / "tiny.pt"), MinkUNetConfig::tiny());
}

TEST(Checkpoint, MismatchTruncationAndForeignFilesAreErrorsWithTheFile) {
  test::TempDir dir;
  MinkUNet net(MinkUNetConfig::tiny());
  const auto file = dir / "tiny.pt";
  save_checkpoint(*net, file);

  MinkUNet other(MinkUNetConfig::minkunet14());
  try {
    load_checkpoint(*other, file);
    FAIL() << "expected a config mismatch";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("widths [8, 8"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("widths [32, 32"), std::string::npos) << e.what();
    EXPECT_EQ(e.context().file, file.string());
  }

  const std::string bytes = read_file(file);
  for (std::size_t keep : {bytes.size() / 2, std::size_t{100}, std::size_t{0}}) {
    write_file_atomic(dir / "cut.pt", bytes.substr(0, keep));
    try {
      load_checkpoint(*net, dir / "cut.pt");
      FAIL() << "expected an error for " << keep << " bytes";
    } catch (const Error& e) {
      EXPECT_EQ(e.context().file, (dir / "cut.pt").string());
    }
  }
  EXPECT_THROW(load_checkpoint(*net, dir / "missing.pt"), Error);

  // A libtorch archive from a newer layout version.
  torch::serialize::OutputArchive newer;
  newer.write("format", c10::IValue(std::string("psa-ssl/minkunet")));
  newer.write("version", c10::IValue(std::int64_t{99}));
  newer.save_to((dir / "newer.pt").string());
  try {
    load_checkpoint(*net, dir / "newer.pt");
    FAIL() << "expected a version error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("version 99"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace psa::trainer
