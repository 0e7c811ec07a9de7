#include <gtest/gtest.h>

#include <ATen/ATen.h>
#include <ATen/core/grad_mode.h>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "psa/trainer/sparse_tensor.hpp"
#include "test_support.hpp"

namespace seg = psa::trainer::seg;
using psa::trainer::MinkUNetConfig;

namespace {

seg::SegModelConfig tiny_config(int classes = 20) {
  seg::SegModelConfig c;
  c.backbone = MinkUNetConfig::tiny();
  c.num_classes = classes;
  return c;
}

// A small voxelised scene: a 6 x 6 x 3 block of voxels with features = coordinates and a constant intensity.
psa::trainer::Voxelization block() {
  psa::PointCloud cloud;
  for (int x = 0; x < 6; ++x)
    for (int y = 0; y < 6; ++y)
      for (int z = 0; z < 3; ++z) cloud.push_back(0.1f * x + 0.05f, 0.1f * y + 0.05f, 0.1f * z + 0.05f, 0.5f);
  return psa::trainer::voxelize(cloud, {});
}

// Makes every parameter and BN statistic distinct from a fresh initialisation, so equal tensors prove a copy.
void scramble(torch::nn::Module& module, double offset) {
  at::NoGradGuard no_grad;
  for (auto& p : module.parameters()) p.add_(at::randn_like(p) * 0.1 + offset);
  for (auto& b : module.buffers())
    if (b.is_floating_point()) b.add_(at::rand_like(b) + offset);
}

}  // namespace

TEST(SegModel, ForwardGivesOneLogitRowPerVoxel) {
  seg::SegModel model(tiny_config(7));
  const psa::trainer::Voxelization v = block();
  const auto batch = psa::trainer::make_voxel_batch({&v}, at::TensorOptions().dtype(at::kFloat));
  const at::Tensor logits = model->forward(batch.tensor);
  EXPECT_EQ(logits.size(0), v.voxels());
  EXPECT_EQ(logits.size(1), 7);
  EXPECT_EQ(model->head_weight().size(1), model->backbone()->output_channels());
}

TEST(SegModel, RejectsBadConfig) {
  EXPECT_THROW(seg::SegModel(tiny_config(1)), psa::UsageError);
  seg::SegModelConfig c = tiny_config();
  c.backbone.widths.pop_back();
  EXPECT_THROW(seg::SegModel{c}, psa::UsageError);
}

// Fine-tuning from a pretrained checkpoint loads every backbone weight and BN statistic.
TEST(SegModel, PretrainedBackboneLoadsEveryTensor) {
  psa::test::TempDir dir;
  at::manual_seed(1);
  psa::trainer::MinkUNet pretrained(MinkUNetConfig::tiny());
  scramble(*pretrained, 0.25);
  psa::trainer::save_checkpoint(*pretrained, dir / "backbone.pt");

  seg::SegModel model(tiny_config());
  seg::load_pretrained_backbone(*model, dir / "backbone.pt");
  const auto source_params = pretrained->named_parameters();
  const auto loaded_params = model->backbone()->named_parameters();
  ASSERT_EQ(source_params.size(), loaded_params.size());
  ASSERT_GT(source_params.size(), 10u);
  for (const auto& item : source_params) {
    const at::Tensor* loaded = loaded_params.find(item.key());
    ASSERT_NE(loaded, nullptr) << item.key();
    EXPECT_TRUE(at::equal(*loaded, item.value())) << item.key();
  }
  const auto source_buffers = pretrained->named_buffers();
  const auto loaded_buffers = model->backbone()->named_buffers();
  ASSERT_EQ(source_buffers.size(), loaded_buffers.size());
  for (const auto& item : source_buffers) {
    const at::Tensor* loaded = loaded_buffers.find(item.key());
    ASSERT_NE(loaded, nullptr) << item.key();
    EXPECT_TRUE(at::equal(*loaded, item.value())) << item.key();
  }
  // Another variant's checkpoint is refused with both configurations named.
  MinkUNetConfig other_config = MinkUNetConfig::tiny();
  other_config.widths.back() = 12;  // a small model of another shape (a full-width one takes seconds to build)
  psa::trainer::MinkUNet other(other_config);
  psa::trainer::save_checkpoint(*other, dir / "other.pt");
  try {
    seg::load_pretrained_backbone(*model, dir / "other.pt");
    FAIL() << "mismatched backbone accepted";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("widths"), std::string::npos) << e.what();
  }
}

TEST(SegModel, SaveLoadRoundTrip) {
  psa::test::TempDir dir;
  at::manual_seed(2);
  seg::SegModelConfig config = tiny_config(17);
  config.dataset = "nuscenes";
  seg::SegModel model(config);
  scramble(*model, -0.1);
  seg::save_seg_model(*model, dir / "model.pt");
  EXPECT_EQ(seg::read_seg_model_config(dir / "model.pt"), config);
  seg::SegModel loaded = seg::load_seg_model(dir / "model.pt");
  EXPECT_EQ(loaded->config(), config);
  const auto a = model->named_parameters(), b = loaded->named_parameters();
  ASSERT_EQ(a.size(), b.size());
  for (const auto& item : a) EXPECT_TRUE(at::equal(*b.find(item.key()), item.value())) << item.key();
  const auto loaded_buffers = loaded->named_buffers();
  for (const auto& item : model->named_buffers()) EXPECT_TRUE(at::equal(*loaded_buffers.find(item.key()), item.value())) << item.key();
  // Same outputs in eval mode.
  model->eval();
  loaded->eval();
  const psa::trainer::Voxelization v = block();
  const auto batch1 = psa::trainer::make_voxel_batch({&v}, at::TensorOptions().dtype(at::kFloat));
  const auto batch2 = psa::trainer::make_voxel_batch({&v}, at::TensorOptions().dtype(at::kFloat));
  EXPECT_TRUE(at::allclose(model->forward(batch1.tensor), loaded->forward(batch2.tensor)));
  // A model of another shape is refused.
  seg::SegModel wrong(tiny_config(20));
  EXPECT_THROW(seg::load_seg_model_weights(*wrong, dir / "model.pt"), psa::Error);
}

TEST(SegModel, RejectsForeignAndTruncatedFiles) {
  psa::test::TempDir dir;
  seg::SegModel model(tiny_config());
  seg::save_seg_model(*model, dir / "model.pt");
  const std::string bytes = psa::read_file(dir / "model.pt");
  psa::write_file_atomic(dir / "truncated.pt", bytes.substr(0, bytes.size() / 2));
  EXPECT_THROW(seg::load_seg_model(dir / "truncated.pt"), psa::Error);
  psa::write_file_atomic(dir / "empty.pt", std::string());
  EXPECT_THROW(seg::load_seg_model(dir / "empty.pt"), psa::Error);
  EXPECT_THROW(seg::load_seg_model(dir / "missing.pt"), psa::Error);
  // A bare MinkUNet checkpoint is not a segmentation model (and vice versa).
  psa::trainer::MinkUNet backbone(MinkUNetConfig::tiny());
  psa::trainer::save_checkpoint(*backbone, dir / "backbone.pt");
  try {
    seg::load_seg_model(dir / "backbone.pt");
    FAIL() << "MinkUNet checkpoint accepted as a segmentation model";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("psa-ssl/segmodel"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("backbone.pt"), std::string::npos) << e.what();
  }
  EXPECT_THROW(psa::trainer::read_checkpoint_config(dir / "model.pt"), psa::Error);
}
