// The detector's BEV pooling (hand values, gradients) and the whole model: shapes, the head prior, which parameters
// the warm-up trains, the geometry channels, and that it learns: 200 steps on one scene make it find the scene's car and
// pedestrian (each with BEV IoU above 0.5).
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/optim/adam.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "psa/common/box_overlap.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/det/detection_model.hpp"
#include "psa/trainer/voxelize.hpp"

namespace psa::trainer::det {
namespace {

TEST(BevScatter, MaximumPerCellAndGradient) {
  BevGrid g;
  g.x_max = 2, g.y_min = -1, g.y_max = 1, g.cell = 1;  // 2 x 2 cells
  at::Tensor features = at::tensor({-1.0F, 4.0F, -3.0F, 2.0F, 5.0F, 1.0F, 7.0F, 7.0F}).reshape({4, 2}).requires_grad_(true);
  const at::Tensor xy = at::tensor({0.5F, -0.5F, 0.7F, -0.2F, 1.5F, 0.5F, 9.0F, 0.0F}).reshape({4, 2});  // last: outside
  const at::Tensor frame = at::tensor({0, 0, 1, 0}, at::kLong);
  const at::Tensor bev = scatter_to_bev(features, xy, frame, 2, g);
  ASSERT_EQ(bev.sizes(), (std::vector<std::int64_t>{2, 2, 2, 2}));
  // Frame 0, cell (0, 0): max(-1, -3) = -1 and max(4, 2) = 4 (negative values survive); other cells 0.
  EXPECT_EQ(bev[0][0][0][0].item<float>(), -1.0F);
  EXPECT_EQ(bev[0][1][0][0].item<float>(), 4.0F);
  EXPECT_EQ(bev[0][0][1][1].item<float>(), 0.0F);
  // Frame 1, cell (1, 1): the third voxel.
  EXPECT_EQ(bev[1][0][1][1].item<float>(), 5.0F);
  EXPECT_EQ(bev[1][1][1][1].item<float>(), 1.0F);
  bev.sum().backward();
  // The gradient reaches each cell's maximum only; the outside voxel gets none.
  EXPECT_EQ(features.grad()[0][0].item<float>(), 1.0F);
  EXPECT_EQ(features.grad()[1][0].item<float>(), 0.0F);
  EXPECT_EQ(features.grad()[0][1].item<float>(), 1.0F);
  EXPECT_EQ(features.grad()[3][0].item<float>(), 0.0F);
  EXPECT_THROW(scatter_to_bev(features, xy.slice(0, 0, 3), frame, 2, g), Error);
  EXPECT_THROW(scatter_to_bev(features, xy, frame, 0, g), UsageError);
}

// A scene of one car (4 x 1.8 x 1.5 m at (8, 2)) and one pedestrian (0.6 x 0.6 x 1.7 m at (12, -3)): points on the
// box faces plus a ground plane, with intensities.
PointCloud scene(std::vector<GtObject>& truth) {
  PointCloud cloud;
  const auto add_box = [&](const Box3D& b) {
    const double c = std::cos(b.yaw), s = std::sin(b.yaw);
    for (double u = -0.5; u <= 0.5; u += 0.05)
      for (double h = -0.5; h <= 0.5; h += 0.08)
        for (int face = 0; face < 4; ++face) {
          const double lx = face < 2 ? (face == 0 ? 0.5 : -0.5) * b.l : u * b.l, ly = face < 2 ? u * b.w : (face == 2 ? 0.5 : -0.5) * b.w;
          cloud.push_back(static_cast<float>(b.cx + c * lx - s * ly), static_cast<float>(b.cy + s * lx + c * ly), static_cast<float>(b.cz + h * b.h), 0.6F);
        }
  };
  Box3D car;
  car.cx = 8, car.cy = 2, car.cz = -0.98, car.l = 4, car.w = 1.8, car.h = 1.5, car.yaw = 0.3;
  Box3D person;
  person.cx = 12, person.cy = -3, person.cz = -0.88, person.l = 0.6, person.w = 0.6, person.h = 1.7, person.yaw = 0;
  add_box(car);
  add_box(person);
  for (double x = 0; x < 16; x += 0.25)
    for (double y = -8; y < 8; y += 0.25) cloud.push_back(static_cast<float>(x), static_cast<float>(y), -1.73F, 0.2F);
  truth = {{car, 0}, {person, 1}};
  return cloud;
}

DetectionModelConfig small_config() {
  DetectionModelConfig c;
  c.backbone = MinkUNetConfig::tiny();
  c.classes = {"Car", "Pedestrian"};
  c.bev_channels = 16;
  c.grid.x_min = 0, c.grid.x_max = 16, c.grid.y_min = -8, c.grid.y_max = 8, c.grid.cell = 0.4;  // 40 x 40
  return c;
}

TEST(DetectionModel, ShapesPriorAndHeadParameters) {
  at::manual_seed(1);
  DetectionModel model(small_config());
  std::vector<GtObject> truth;
  const PointCloud cloud = scene(truth);
  const Voxelization v = voxelize(cloud, {});
  const VoxelBatch batch = make_voxel_batch({&v, &v}, at::TensorOptions().dtype(at::kFloat));
  const DetectionOutput out = model->forward(batch);
  EXPECT_EQ(out.logits.sizes(), (std::vector<std::int64_t>{2, 2, 40, 40}));
  EXPECT_EQ(out.regression.sizes(), (std::vector<std::int64_t>{2, kCenterRegression, 40, 40}));
  // Before training every cell is near the prior (0.1): the bias dominates the small random weights.
  EXPECT_NEAR(at::sigmoid(out.logits).mean().item<double>(), 0.1, 0.05);
  // The warm-up parameters exclude the backbone's.
  const auto head = model->head_parameters();
  std::size_t all = model->parameters().size(), backbone = model->backbone()->parameters().size();
  EXPECT_EQ(head.size(), all - backbone);
  DetectionModelConfig bad = small_config();
  bad.heatmap_prior = 1;
  EXPECT_THROW(DetectionModel{bad}, UsageError);
  bad = small_config();
  bad.classes = {"Car", "A,B"};
  EXPECT_THROW(DetectionModel{bad}, UsageError);
}

// head_channels puts a 3 x 3 conv + BN + ReLU of its own before each head: the outputs keep their shapes and prior,
// the hidden layers count as head parameters (the warm-up trains them), and the model file keeps the width.
TEST(DetectionModel, SeparateHeadLayers) {
  at::manual_seed(3);
  DetectionModelConfig c = small_config();
  const std::size_t plain = DetectionModel(c)->parameters().size();
  c.head_channels = 8;
  DetectionModel model(c);
  // Two hidden layers of conv weight + BN weight and bias each.
  EXPECT_EQ(model->parameters().size(), plain + 6);
  EXPECT_EQ(model->head_parameters().size(), model->parameters().size() - model->backbone()->parameters().size());
  std::vector<GtObject> truth;
  const PointCloud cloud = scene(truth);
  const Voxelization v = voxelize(cloud, {});
  const VoxelBatch batch = make_voxel_batch({&v}, at::TensorOptions().dtype(at::kFloat));
  const DetectionOutput out = model->forward(batch);
  EXPECT_EQ(out.logits.sizes(), (std::vector<std::int64_t>{1, 2, 40, 40}));
  EXPECT_EQ(out.regression.sizes(), (std::vector<std::int64_t>{1, kCenterRegression, 40, 40}));
  EXPECT_NEAR(at::sigmoid(out.logits).mean().item<double>(), 0.1, 0.05);
  const auto dir = std::filesystem::temp_directory_path() / ("psa_det_heads_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  save_detection_model(*model, dir / "model.pt");
  DetectionModel loaded = load_detection_model(dir / "model.pt");
  EXPECT_EQ(loaded->config().head_channels, 8);
  model->eval();
  loaded->eval();
  EXPECT_TRUE(at::equal(loaded->forward(batch).regression, model->forward(batch).regression));
  std::filesystem::remove_all(dir);
  c.head_channels = -1;
  EXPECT_THROW(DetectionModel{c}, UsageError);
}

// Prediction evaluates the regression head only at the decoded peaks: regression_at equals the dense head's values
// at those cells (with and without the hidden layer, at the map's borders too), and decoding through it finds the
// same boxes.
TEST(DetectionModel, RegressionAtTheCellsEqualsTheDenseHead) {
  std::vector<GtObject> truth;
  const PointCloud cloud = scene(truth);
  const Voxelization v = voxelize(cloud, {});
  const VoxelBatch batch = make_voxel_batch({&v}, at::TensorOptions().dtype(at::kFloat));
  for (const int hidden : {0, 8}) {
    at::manual_seed(5);
    DetectionModelConfig c = small_config();
    c.head_channels = hidden;
    DetectionModel model(c);
    // Non-trivial batch-norm statistics: a few training-mode passes.
    for (int k = 0; k < 3; ++k) (void)model->forward(batch);
    model->eval();
    const DetectionOutput dense = model->forward(batch);
    const DetectionFeatures features = model->forward_features(batch);
    EXPECT_TRUE(at::equal(features.logits, dense.logits));
    const std::int64_t cols = c.grid.cols(), cells_total = c.grid.rows() * cols;
    const at::Tensor cells = at::tensor({std::int64_t{0}, cols - 1, 5 * cols + 7, cells_total - cols, cells_total - 1, 20 * cols + 20}, at::kLong);
    const at::Tensor rows = model->regression_at(features.trunk[0], cells);
    const at::Tensor expected = dense.regression[0].reshape({kCenterRegression, -1}).index_select(1, cells).t();
    EXPECT_LT((rows - expected).abs().max().item<double>(), 1e-5) << "head_channels " << hidden;
    const auto a = decode_centers(dense.logits[0], dense.regression[0], c.grid, 20, 0.0);
    const auto b = decode_centers(features.logits[0], [&](const at::Tensor& k) { return model->regression_at(features.trunk[0], k); }, c.grid, 20, 0.0);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      EXPECT_NEAR(a[k].box.cx, b[k].box.cx, 1e-5);
      EXPECT_NEAR(a[k].box.l, b[k].box.l, 1e-5);
      EXPECT_EQ(a[k].cls, b[k].cls);
    }
    model->train();
    EXPECT_THROW(model->regression_at(features.trunk[0], cells), Error);
  }
}

// With bev_geometry the heads see three more channels after the backbone's: each cell's highest z, minus its lowest
// z, and its occupancy. A 1 x 1 regression head that copies those channels reads them back exactly.
TEST(DetectionModel, GeometryChannelsCarryEachCellsHeights) {
  at::manual_seed(2);
  DetectionModelConfig c = small_config();
  c.bev_layers = 0;  // heads straight on the BEV map
  PointCloud cloud;
  cloud.push_back(1.1F, 0.1F, -1.5F, 0.5F);  // cell (2, 20) at 0.4 m: z -1.5 and 0.25 (voxels 0.1 m apart)
  cloud.push_back(1.1F, 0.1F, 0.25F, 0.5F);
  cloud.push_back(5.0F, -3.0F, -0.5F, 0.5F);  // cell (12, 12): one voxel
  const Voxelization v = voxelize(cloud, {});
  const VoxelBatch batch = make_voxel_batch({&v}, at::TensorOptions().dtype(at::kFloat));
  for (const bool geometry : {true, false}) {
    c.bev_geometry = geometry;
    DetectionModel model(c);
    model->eval();
    auto* regression = model->named_modules()["regression"]->as<torch::nn::Conv2dImpl>();
    ASSERT_NE(regression, nullptr);
    const std::int64_t features = model->backbone()->output_channels();
    ASSERT_EQ(regression->weight.size(1), features + (geometry ? 3 : 0));
    if (!geometry) continue;
    {
      at::NoGradGuard no_grad;
      regression->weight.zero_();
      regression->bias.zero_();
      for (std::int64_t k = 0; k < 3; ++k) regression->weight[k][features + k][0][0] = 1;
    }
    const at::Tensor r = model->forward(batch).regression[0];
    // Voxel features are the representative point's (x, y, z): the voxel's own z, not its centre.
    EXPECT_FLOAT_EQ(r[0][2][20].item<float>(), 0.25F);
    EXPECT_FLOAT_EQ(r[1][2][20].item<float>(), 1.5F);
    EXPECT_FLOAT_EQ(r[2][2][20].item<float>(), 1.0F);
    EXPECT_FLOAT_EQ(r[0][12][12].item<float>(), -0.5F);
    EXPECT_FLOAT_EQ(r[1][12][12].item<float>(), 0.5F);
    EXPECT_FLOAT_EQ(r[2][0][0].item<float>(), 0.0F);  // empty cell
    EXPECT_FLOAT_EQ(r[0][0][0].item<float>(), 0.0F);
  }
  // The model file keeps the switch.
  const auto dir = std::filesystem::temp_directory_path() / ("psa_det_geometry_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (const bool geometry : {true, false}) {
    c.bev_geometry = geometry;
    DetectionModel model(c);
    save_detection_model(*model, dir / "model.pt");
    EXPECT_EQ(read_detection_model_config(dir / "model.pt").bev_geometry, geometry);
    EXPECT_EQ(load_detection_model(dir / "model.pt")->config(), c);
  }
  std::filesystem::remove_all(dir);
}

TEST(DetectionModel, LearnsToFindTheObjectsOfOneScene) {
  at::manual_seed(3);
  const DetectionModelConfig config = small_config();
  DetectionModel model(config);
  std::vector<GtObject> truth;
  const PointCloud cloud = scene(truth);
  const Voxelization v = voxelize(cloud, {});
  const VoxelBatch batch = make_voxel_batch({&v}, at::TensorOptions().dtype(at::kFloat));
  const CenterTargets t = make_center_targets(truth, config.num_classes(), config.grid);
  torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(3e-3));
  double first = 0, last = 0;
  for (int step = 0; step < 200; ++step) {
    adam.zero_grad();
    const DetectionOutput out = model->forward(batch);
    const at::Tensor loss = center_focal_loss(out.logits, t.heatmap.unsqueeze(0)) + center_regression_loss(out.regression[0], t.index, t.regression);
    loss.backward();
    adam.step();
    (step == 0 ? first : last) = loss.item<double>();
  }
  EXPECT_LT(last, 0.3 * first) << first << " -> " << last;
  model->eval();
  const DetectionOutput out = model->forward(batch);
  const auto found = decode_centers(out.logits[0], out.regression[0], config.grid, 10, 0.3);
  ASSERT_GE(found.size(), 2u);
  for (const GtObject& g : truth) {
    double best = 0;
    for (const Detection& d : found)
      if (d.cls == g.cls) best = std::max(best, bev_iou(d.box, g.box));
    EXPECT_GT(best, 0.5) << "class " << g.cls;
  }
}

}  // namespace
}  // namespace psa::trainer::det
