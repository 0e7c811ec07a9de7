#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <nlohmann/json.hpp>

#include "psa/common/error.hpp"
#include "psa/trainer/seg/confusion_matrix.hpp"

namespace seg = psa::trainer::seg;

namespace {

std::vector<std::string> names(int n) {
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) out.push_back("class" + std::to_string(i));
  return out;
}

}  // namespace

// Hand-computed: GT [1,1,2,2,3,0], prediction [1,2,2,2,1,3], ignore 0 (the last point is not counted).
// Class 1: TP 1, GT 2, predicted 2 -> 1/3. Class 2: TP 2, GT 2, predicted 3 -> 2/3. Class 3: TP 0, GT 1,
// predicted 0 (the prediction 3 fell on an ignored point) -> 0. mIoU = 1/3, accuracy 3/5.
TEST(ConfusionMatrix, HandComputedIoU) {
  seg::ConfusionMatrix cm(4, 0);
  const std::vector<std::uint16_t> gt{1, 1, 2, 2, 3, 0}, pred{1, 2, 2, 2, 1, 3};
  cm.add(gt, pred);
  EXPECT_EQ(cm.total(), 5u);
  EXPECT_EQ(cm.count(1, 2), 1u);
  EXPECT_EQ(cm.count(2, 2), 2u);
  EXPECT_EQ(cm.count(0, 3), 0u);
  const std::vector<double> iou = cm.iou();
  EXPECT_TRUE(std::isnan(iou[0]));
  EXPECT_NEAR(iou[1], 1.0 / 3, 1e-12);
  EXPECT_NEAR(iou[2], 2.0 / 3, 1e-12);
  EXPECT_NEAR(iou[3], 0.0, 1e-12);
  EXPECT_NEAR(cm.mean_iou(), 1.0 / 3, 1e-12);
  EXPECT_NEAR(cm.mean_iou_all_classes(), cm.mean_iou(), 1e-12);  // every class occurs
  EXPECT_NEAR(cm.accuracy(), 0.6, 1e-12);
}

// A class absent from the GT but predicted has IoU 0 and counts; one absent from both has none and does not.
TEST(ConfusionMatrix, AbsentClasses) {
  seg::ConfusionMatrix cm(5, 0);
  cm.add(1, 1, 3);
  cm.add(1, 2, 1);  // class 2: never in the GT, predicted once -> IoU 0
  // class 3 and 4: nowhere -> NaN, left out of the mean
  const std::vector<double> iou = cm.iou();
  EXPECT_NEAR(iou[1], 3.0 / 4, 1e-12);
  EXPECT_EQ(iou[2], 0.0);
  EXPECT_TRUE(std::isnan(iou[3]));
  EXPECT_TRUE(std::isnan(iou[4]));
  EXPECT_NEAR(cm.mean_iou(), (0.75 + 0.0) / 2, 1e-12);
  // SemanticKITTI's convention: all four classes but the ignore one, the absent ones as 0.
  EXPECT_NEAR(cm.mean_iou_all_classes(), 0.75 / 4, 1e-12);
  const nlohmann::json j = nlohmann::json::parse(cm.to_json(names(5)));
  EXPECT_NEAR(j["miou_all_classes"].get<double>(), 0.75 / 4, 1e-12);
  EXPECT_NE(cm.to_text(names(5)).find("mIoU over all 4 classes (SemanticKITTI convention, absent classes as 0) 18.75 %"), std::string::npos)
      << cm.to_text(names(5));
}

// Predicting the ignore class on a labelled point is a miss for the true class and no false positive anywhere.
TEST(ConfusionMatrix, PredictedIgnoreIsAMiss) {
  seg::ConfusionMatrix cm(3, 0);
  cm.add(std::vector<std::uint16_t>{1, 1, 2}, std::vector<std::uint16_t>{1, 0, 2});
  EXPECT_NEAR(cm.iou()[1], 0.5, 1e-12);
  EXPECT_NEAR(cm.iou()[2], 1.0, 1e-12);
  EXPECT_NEAR(cm.mean_iou(), 0.75, 1e-12);
  EXPECT_NEAR(cm.accuracy(), 2.0 / 3, 1e-12);
}

TEST(ConfusionMatrix, EmptyHasNoMetrics) {
  seg::ConfusionMatrix cm(3, 0);
  cm.add(std::vector<std::uint16_t>{}, std::vector<std::uint16_t>{});
  cm.add(std::vector<std::uint16_t>{0, 0}, std::vector<std::uint16_t>{1, 2});  // only ignored points
  EXPECT_EQ(cm.total(), 0u);
  EXPECT_TRUE(std::isnan(cm.mean_iou()));
  EXPECT_TRUE(std::isnan(cm.accuracy()));
  const nlohmann::json j = nlohmann::json::parse(cm.to_json(names(3)));
  EXPECT_TRUE(j["miou"].is_null());
  EXPECT_TRUE(j["miou_all_classes"].is_null());
  EXPECT_TRUE(std::isnan(cm.mean_iou_all_classes()));
}

TEST(ConfusionMatrix, NoIgnoreClassCountsEverything) {
  seg::ConfusionMatrix cm(2, -1);
  cm.add(std::vector<std::uint16_t>{0, 0, 1, 1}, std::vector<std::uint16_t>{0, 1, 1, 1});
  EXPECT_EQ(cm.total(), 4u);
  EXPECT_NEAR(cm.iou()[0], 0.5, 1e-12);
  EXPECT_NEAR(cm.iou()[1], 2.0 / 3, 1e-12);
}

TEST(ConfusionMatrix, RejectsBadInput) {
  EXPECT_THROW(seg::ConfusionMatrix(0, -1), psa::UsageError);
  EXPECT_THROW(seg::ConfusionMatrix(3, 3), psa::UsageError);
  seg::ConfusionMatrix cm(3, 0);
  try {
    cm.add(std::vector<std::uint16_t>{1, 2, 1}, std::vector<std::uint16_t>{1, 2});
    FAIL() << "mismatched sizes accepted";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("prediction has 2 entries, ground truth has 3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(cm.add(std::vector<std::uint16_t>{1, 3}, std::vector<std::uint16_t>{1, 1}), psa::Error);
  EXPECT_THROW(cm.add(std::vector<std::uint16_t>{1}, std::vector<std::uint16_t>{7}), psa::Error);
  EXPECT_THROW(cm.add(-1, 1), psa::Error);
  EXPECT_THROW(cm.to_text(names(2)), psa::Error);
  seg::ConfusionMatrix other(4, 0);
  EXPECT_THROW(cm.merge(other), psa::Error);
}

TEST(ConfusionMatrix, MergeAddsCounts) {
  seg::ConfusionMatrix a(3, 0), b(3, 0);
  a.add(1, 1, 2);
  b.add(1, 2, 1);
  b.add(2, 2, 5);
  a.merge(b);
  EXPECT_EQ(a.count(1, 1), 2u);
  EXPECT_EQ(a.count(1, 2), 1u);
  EXPECT_EQ(a.count(2, 2), 5u);
  EXPECT_EQ(a.total(), 8u);
}

TEST(ConfusionMatrix, JsonAndText) {
  seg::ConfusionMatrix cm(4, 0);
  cm.add(std::vector<std::uint16_t>{1, 1, 2, 2, 3, 0}, std::vector<std::uint16_t>{1, 2, 2, 2, 1, 3});
  const nlohmann::json j = nlohmann::json::parse(cm.to_json(names(4)));
  EXPECT_EQ(j["classes"].size(), 4u);
  EXPECT_EQ(j["ignore_class"], 0);
  EXPECT_EQ(j["points"], 5);
  EXPECT_TRUE(j["iou"][0].is_null());
  EXPECT_NEAR(j["iou"][2].get<double>(), 2.0 / 3, 1e-12);
  EXPECT_NEAR(j["miou"].get<double>(), 1.0 / 3, 1e-12);
  EXPECT_EQ(j["matrix"][2][2], 2);
  EXPECT_EQ(j["matrix"][3][1], 1);
  EXPECT_EQ(j["matrix"][0][3], 0);  // ignored ground truth is never stored
  const std::string text = cm.to_text(names(4));
  EXPECT_NE(text.find("mIoU 33.33 %"), std::string::npos) << text;
  EXPECT_NE(text.find("66.67"), std::string::npos) << text;
}
