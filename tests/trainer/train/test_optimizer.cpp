// SGD with Nesterov momentum and weight decay against the hand-written update, learning-rate setting, and gradient
// clipping by total norm.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/optim/sgd.h>

#include <cmath>

#include "psa/common/error.hpp"
#include "psa/trainer/train/gradient_clipping.hpp"
#include "psa/trainer/train/sgd.hpp"

namespace psa::trainer::train {
namespace {

TEST(Sgd, NesterovUpdateWithWeightDecayMatchesTheFormula) {
  at::Tensor w = at::tensor({1.0, -2.0}, at::kDouble).requires_grad_(true);
  SgdParams p;  // lr 0.12, momentum 0.9, nesterov, wd 1e-4
  auto sgd = make_sgd({w}, p);
  // Two steps with gradient g = (0.5, 0.25); torch: d = g + wd w; buf = m buf + d; w -= lr (d + m buf).
  double w0[2] = {1.0, -2.0}, buf[2] = {0, 0};
  const double g[2] = {0.5, 0.25};
  for (int step = 0; step < 2; ++step) {
    w.mutable_grad() = at::tensor({g[0], g[1]}, at::kDouble);
    if (step == 1) set_learning_rate(*sgd, 0.06);
    const double lr = step == 0 ? 0.12 : 0.06;
    sgd->step();
    for (int i = 0; i < 2; ++i) {
      const double d = g[i] + 1e-4 * w0[i];
      buf[i] = step == 0 ? d : 0.9 * buf[i] + d;
      w0[i] -= lr * (d + 0.9 * buf[i]);
      EXPECT_NEAR(w[i].item<double>(), w0[i], 1e-14) << "step " << step << " element " << i;
    }
  }
}

TEST(Sgd, RejectsBadParameters) {
  at::Tensor w = at::zeros({2}).requires_grad_(true);
  SgdParams p;
  p.lr = -1;
  EXPECT_THROW(make_sgd({w}, p), UsageError);
  p = {};
  p.momentum = 0;  // Nesterov needs momentum
  EXPECT_THROW(make_sgd({w}, p), UsageError);
  p = {};
  p.weight_decay = std::nan("");
  EXPECT_THROW(make_sgd({w}, p), UsageError);
  EXPECT_THROW(make_sgd({}, SgdParams{}), UsageError);
}

TEST(GradientClipping, ScalesToTheMaximumNormAndReportsTheOriginal) {
  at::Tensor a = at::zeros({2}).requires_grad_(true), b = at::zeros({1}).requires_grad_(true), unused = at::zeros({3}).requires_grad_(true);
  a.mutable_grad() = at::tensor({3.0f, 0.0f});
  b.mutable_grad() = at::tensor({4.0f});
  EXPECT_NEAR(clip_gradient_norm({a, b, unused}, 10), 5.0, 1e-6);  // below the limit: untouched
  EXPECT_FLOAT_EQ(a.grad()[0].item<float>(), 3.0f);
  EXPECT_NEAR(clip_gradient_norm({a, b, unused}, 1), 5.0, 1e-6);
  EXPECT_NEAR(a.grad()[0].item<float>(), 0.6f, 1e-6);
  EXPECT_NEAR(b.grad()[0].item<float>(), 0.8f, 1e-6);
  EXPECT_NEAR(clip_gradient_norm({a, b}, 0), 1.0, 1e-5);  // 0 = measure only
  EXPECT_EQ(clip_gradient_norm({unused}, 1), 0.0);
}

TEST(GradientClipping, NonFiniteNormLeavesGradientsForTheCaller) {
  at::Tensor a = at::zeros({2}).requires_grad_(true);
  a.mutable_grad() = at::tensor({NAN, 1.0f});
  EXPECT_TRUE(std::isnan(clip_gradient_norm({a}, 1)));
  EXPECT_FLOAT_EQ(a.grad()[1].item<float>(), 1.0f);
  a.mutable_grad() = at::tensor({INFINITY, 1.0f});
  EXPECT_TRUE(std::isinf(clip_gradient_norm({a}, 1)));
}

}  // namespace
}  // namespace psa::trainer::train
