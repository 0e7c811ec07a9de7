#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include "psa/common/error.hpp"
#include "psa/trainer/seg/seg_loss.hpp"

namespace seg = psa::trainer::seg;

namespace {

at::Tensor probs(std::vector<double> values, std::int64_t rows, std::int64_t cols) {
  return at::tensor(values, at::kDouble).view({rows, cols});
}

at::Tensor labels(std::vector<std::int64_t> values) { return at::tensor(values, at::kLong); }

}  // namespace

// By hand (no ignore): p = [[.8 .2] [.4 .6] [.3 .7]], y = [0 0 1].
// Class 0: errors [.2 .6 .3] -> sorted [.6 .3 .2] with foreground [1 0 1]; G = 2, Jaccard [1/2 2/3 1], its
// differences [1/2 1/6 1/3], loss .6/2 + .3/6 + .2/3 = 5/12.
// Class 1: errors [.2 .6 .3] -> sorted [.6 .3 .2] with foreground [0 1 0]; G = 1, Jaccard [1/2 1 1], differences
// [1/2 1/2 0], loss .3 + .15 = .45. Mean (5/12 + .45) / 2 = 0.4333...
TEST(LovaszSoftmax, HandComputedThreePoints) {
  const at::Tensor p = probs({0.8, 0.2, 0.4, 0.6, 0.3, 0.7}, 3, 2);
  const double loss = seg::lovasz_softmax(p, labels({0, 0, 1}), -1).item<double>();
  EXPECT_NEAR(loss, (5.0 / 12 + 0.45) / 2, 1e-12);
}

TEST(LovaszGrad, HandComputed) {
  const at::Tensor g = seg::lovasz_grad(at::tensor(std::vector<double>{1, 0, 1}, at::kDouble));
  EXPECT_NEAR(g[0].item<double>(), 0.5, 1e-12);
  EXPECT_NEAR(g[1].item<double>(), 1.0 / 6, 1e-12);
  EXPECT_NEAR(g[2].item<double>(), 1.0 / 3, 1e-12);
}

// With hard 0/1 probabilities the Lovász extension equals the Jaccard loss 1 - IoU per class:
// y = [0 1], both predicted 1 -> class 0 IoU 0 (loss 1), class 1 IoU 1/2 (loss 1/2), mean 3/4.
TEST(LovaszSoftmax, HardPredictionsGiveOneMinusIoU) {
  const at::Tensor p = probs({0, 1, 0, 1}, 2, 2);
  EXPECT_NEAR(seg::lovasz_softmax(p, labels({0, 1}), -1).item<double>(), 0.75, 1e-12);
  const at::Tensor perfect = probs({1, 0, 0, 1}, 2, 2);
  EXPECT_NEAR(seg::lovasz_softmax(perfect, labels({0, 1}), -1).item<double>(), 0.0, 1e-12);
}

// Ignored points and classes absent from the labels change nothing: the hand case with an extra ignore class 0 in
// front and one more point labelled 0.
TEST(LovaszSoftmax, IgnoreAndAbsentClasses) {
  const at::Tensor p = probs({0.0, 0.8, 0.2, 0.0, 0.4, 0.6, 0.0, 0.3, 0.7, 0.5, 0.25, 0.25}, 4, 3);
  EXPECT_NEAR(seg::lovasz_softmax(p, labels({1, 1, 2, 0}), 0).item<double>(), (5.0 / 12 + 0.45) / 2, 1e-12);
}

TEST(LovaszSoftmax, AllIgnoredIsZeroWithGradient) {
  const at::Tensor p = probs({0.5, 0.5, 0.2, 0.8}, 2, 2).requires_grad_(true);
  const at::Tensor loss = seg::lovasz_softmax(p, labels({0, 0}), 0);
  EXPECT_EQ(loss.item<double>(), 0.0);
  loss.backward();
  ASSERT_TRUE(p.grad().defined());
  EXPECT_EQ(p.grad().abs().sum().item<double>(), 0.0);
}

TEST(LovaszSoftmax, RejectsMismatchedShapes) {
  EXPECT_THROW(seg::lovasz_softmax(probs({0.5, 0.5}, 1, 2), labels({0, 1}), 0), psa::Error);
  EXPECT_THROW(seg::lovasz_softmax(at::ones({4}, at::kDouble), labels({0, 1, 0, 1}), 0), psa::Error);
  EXPECT_THROW(seg::segmentation_loss(at::ones({3, 2}), labels({0, 1}), {}), psa::Error);
}

// Central finite differences in double against autograd, through the softmax, for Lovász alone and for the
// full CE + Lovász loss. Random logits keep the errors distinct, away from the sort's kinks.
TEST(LovaszSoftmax, GradientMatchesFiniteDifferences) {
  at::manual_seed(7);
  const at::Tensor logits0 = at::randn({7, 4}, at::kDouble);
  const at::Tensor y = labels({1, 2, 3, 1, 0, 2, 2});
  for (int which = 0; which < 2; ++which) {
    auto f = [&](const at::Tensor& x) {
      return which == 0 ? seg::lovasz_softmax(at::softmax(x, 1), y, 0) : seg::segmentation_loss(x, y, {}).total;
    };
    const at::Tensor x = logits0.clone().requires_grad_(true);
    f(x).backward();
    const at::Tensor analytic = x.grad().clone();
    const double h = 1e-6;
    double worst = 0;
    for (std::int64_t i = 0; i < logits0.numel(); ++i) {
      at::Tensor plus = logits0.clone(), minus = logits0.clone();
      plus.view({-1})[i] += h;
      minus.view({-1})[i] -= h;
      const double numeric = (f(plus).item<double>() - f(minus).item<double>()) / (2 * h);
      worst = std::max(worst, std::abs(numeric - analytic.view({-1})[i].item<double>()));
    }
    EXPECT_LT(worst, 1e-6) << (which == 0 ? "lovasz" : "ce + lovasz");
    EXPECT_GT(analytic.abs().sum().item<double>(), 1e-3);  // a zero gradient would pass trivially
  }
}

TEST(SegmentationLoss, CrossEntropyIgnoresClassZeroAndWeightsAdd) {
  at::manual_seed(3);
  const at::Tensor logits = at::randn({5, 3}, at::kDouble);
  const at::Tensor y = labels({0, 1, 2, 2, 0});
  const seg::SegLoss loss = seg::segmentation_loss(logits, y, {});
  // CE over the three labelled points only.
  const at::Tensor logp = at::log_softmax(logits, 1);
  const double expected_ce = -(logp[1][1] + logp[2][2] + logp[3][2]).item<double>() / 3;
  EXPECT_NEAR(loss.cross_entropy.item<double>(), expected_ce, 1e-12);
  EXPECT_NEAR(loss.total.item<double>(), loss.cross_entropy.item<double>() + loss.lovasz.item<double>(), 1e-12);
  seg::SegLossParams weighted;
  weighted.cross_entropy_weight = 2;
  weighted.lovasz_weight = 0.5;
  const seg::SegLoss w = seg::segmentation_loss(logits, y, weighted);
  EXPECT_NEAR(w.total.item<double>(), 2 * expected_ce + 0.5 * loss.lovasz.item<double>(), 1e-12);
}

TEST(SegmentationLoss, AllIgnoredIsFiniteZero) {
  const at::Tensor logits = at::randn({3, 4}, at::kDouble).requires_grad_(true);
  const seg::SegLoss loss = seg::segmentation_loss(logits, labels({0, 0, 0}), {});
  EXPECT_EQ(loss.total.item<double>(), 0.0);
  loss.total.backward();
  EXPECT_TRUE(logits.grad().defined());
}
