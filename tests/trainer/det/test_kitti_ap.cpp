// The KITTI detection metrics against hand-computed cases: perfect detections and the devkit's count-based score
// thresholds (1 GT object gives R40 = 0), IoU just above and below the threshold, ignored small detections, the
// neighbour class, DontCare regions, a precision/recall curve computed by hand, difficulty filtering, folders and
// bad input.
#include <gtest/gtest.h>

#include <cmath>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/det/kitti_ap.hpp"
#include "expect_error.hpp"
#include "test_support.hpp"

namespace psa::trainer::det {
namespace {

using data::KittiObject;

// A car 4 x 1.6 x 1.5 m at (x, z) in the camera frame with a 2-D box of height `px` pixels, fully visible.
KittiObject car(double x, double z, double px = 60, const char* type = "Car") {
  KittiObject o;
  o.type = type;
  o.bbox = {100 * x + 500, 100, 100 * x + 560, 100 + px};
  o.h = 1.5;
  o.w = 1.6;
  o.l = 4.0;
  o.x = x;
  o.y = 1.6;
  o.z = z;
  o.rotation_y = 0.3;
  return o;
}

KittiObject scored(KittiObject o, double score) {
  o.score = score;
  return o;
}

KittiApEntry entry(const std::vector<KittiApEntry>& all, const std::string& cls, KittiMetric metric, int difficulty, int set = 0) {
  for (const auto& e : all)
    if (e.cls == cls && e.metric == metric && e.difficulty == difficulty && e.overlap_set == set) return e;
  throw std::runtime_error("no entry");
}

// n cars spread over frames of 5, each detected exactly, scores distinct.
std::vector<KittiEvalFrame> perfect(int n) {
  std::vector<KittiEvalFrame> frames;
  for (int i = 0; i < n; ++i) {
    if (i % 5 == 0) frames.push_back({"f" + std::to_string(i / 5), {}, {}});
    const KittiObject c = car(-8.0 + 4.0 * (i % 5), 20.0 + i % 3);
    frames.back().gt.push_back(c);
    frames.back().detections.push_back(scored(c, 1.0 - 0.001 * i));
  }
  return frames;
}

TEST(KittiAp, PerfectDetectionsAndTheCountBasedThresholds) {
  KittiEvalParams cars;
  cars.classes = {"Car"};
  // 41 or more valid objects: 41 thresholds, 100 everywhere.
  for (int n : {41, 60}) {
    const auto all = evaluate_kitti(perfect(n), cars);
    ASSERT_EQ(all.size(), 18u);  // 3 metrics x 3 difficulties x 2 overlap sets
    for (const auto& e : all) {
      EXPECT_NEAR(e.ap_r40, 100.0, 1e-9) << n << " " << to_string(e.metric) << " " << e.difficulty;
      EXPECT_NEAR(e.ap_r11, 100.0, 1e-9);
      EXPECT_EQ(e.valid_gt, n);
      EXPECT_EQ(e.thresholds, 41);
    }
  }
  // Fewer objects, fewer thresholds: precision is 0 past the last one although every object was found.
  struct Case {
    int n;
    double r40, r11;
  };
  for (const Case c : {Case{1, 0.0, 100.0 / 11}, Case{2, 2.5, 100.0 / 11}, Case{10, 22.5, 300.0 / 11}, Case{40, 97.5, 1000.0 / 11}}) {
    const KittiApEntry e = entry(evaluate_kitti(perfect(c.n), cars), "Car", KittiMetric::box3d, 1);
    EXPECT_EQ(e.thresholds, c.n);
    EXPECT_NEAR(e.ap_r40, c.r40, 1e-9) << c.n;
    EXPECT_NEAR(e.ap_r11, c.r11, 1e-9) << c.n;
  }
  // No GT of the class: 0, no thresholds.
  const KittiApEntry none = entry(evaluate_kitti({{"empty", {}, {}}}, cars), "Car", KittiMetric::bev, 0);
  EXPECT_EQ(none.valid_gt, 0);
  EXPECT_EQ(none.ap_r40, 0.0);
}

TEST(KittiAp, HandComputedPrecisionRecallCurve) {
  // Two cars; detections: 0.9 on car 1, 0.8 on nothing, 0.7 on car 2. The true positives' scores 0.9 and 0.7 are
  // both thresholds; at 0.9 precision 1 (recall 1/2), at 0.7 precision 2/3 (recall 1). R40 = (2/3) / 40, R11 =
  // 1 / 11 (sample point 0 only).
  KittiEvalFrame f{"f", {car(-5, 20), car(5, 20)}, {}};
  f.detections = {scored(car(-5, 20), 0.9), scored(car(0, 40), 0.8), scored(car(5, 20), 0.7)};
  KittiEvalParams p;
  p.classes = {"Car"};
  const KittiApEntry e = entry(evaluate_kitti({f}, p), "Car", KittiMetric::box3d, 0);
  EXPECT_EQ(e.thresholds, 2);
  EXPECT_NEAR(e.precision[0], 1.0, 1e-12);
  EXPECT_NEAR(e.precision[1], 2.0 / 3.0, 1e-12);
  EXPECT_EQ(e.precision[2], 0.0);
  EXPECT_NEAR(e.recall[0], 1.0, 1e-12);  // monotone from the right: the best recall at or past each point
  EXPECT_NEAR(e.ap_r40, 100.0 * (2.0 / 3.0) / 40.0, 1e-9);
  EXPECT_NEAR(e.ap_r11, 100.0 / 11.0, 1e-9);
}

TEST(KittiAp, IouThresholdFlipsTruePositiveToFalsePositive) {
  KittiEvalParams p;
  p.classes = {"Car"};
  // Along the car's length (l = 4 along rotation_y 0.3) a shift s leaves IoU (4 - s) / (4 + s): 0.7 at s = 12/17.
  const double s_edge = 12.0 / 17.0;
  const double c = std::cos(0.3), sn = std::sin(0.3);
  for (const double s : {s_edge - 0.01, s_edge + 0.01}) {
    std::vector<KittiEvalFrame> frames = perfect(45);
    KittiObject& d = frames[0].detections[0];
    d.x += c * s;   // heading in the camera frame: x' = cos(ry) * along, z' = -sin(ry) * along
    d.z -= sn * s;
    const auto all = evaluate_kitti(frames, p);
    const bool matches = s < s_edge;
    // 45 objects: one shifted. Missing it costs one TP and adds one FP at the top score.
    const KittiApEntry strict = entry(all, "Car", KittiMetric::box3d, 0, 0);
    if (matches) EXPECT_NEAR(strict.ap_r40, 100.0, 1e-9) << s;
    else EXPECT_LT(strict.ap_r40, 99.0) << s;
    // The loose 3-D threshold (0.5) still matches both shifts.
    EXPECT_NEAR(entry(all, "Car", KittiMetric::box3d, 0, 1).ap_r40, 100.0, 1e-9) << s;
    // BEV IoU is the same as 3-D here (same heights), and the 2-D boxes did not move.
    EXPECT_EQ(entry(all, "Car", KittiMetric::bev, 0, 0).ap_r40 == 100.0, matches);
    EXPECT_NEAR(entry(all, "Car", KittiMetric::image, 0, 0).ap_r40, 100.0, 1e-9);
  }
}

TEST(KittiAp, IgnoredDetectionsAndNeighbourClasses) {
  KittiEvalParams p;
  p.classes = {"Car"};
  // Moderate needs 25 px. A detection of 24 px on a 24-px GT car: the GT is too small (ignored), so is the
  // detection; an unmatched 24-px detection is no false positive either.
  {
    std::vector<KittiEvalFrame> frames = perfect(45);
    frames[0].gt.push_back(car(0, 60, 24));
    frames[0].detections.push_back(scored(car(0, 60, 24), 0.999));
    frames[0].detections.push_back(scored(car(0, 80, 24), 0.9995));
    EXPECT_NEAR(entry(evaluate_kitti(frames, p), "Car", KittiMetric::box3d, 1).ap_r40, 100.0, 1e-9);
    // One pixel taller, the unmatched detection counts: a false positive at the top score.
    frames[0].detections.back().bbox[3] += 1.0;
    EXPECT_LT(entry(evaluate_kitti(frames, p), "Car", KittiMetric::box3d, 1).ap_r40, 100.0);
  }
  // A Van predicted as Car is neither TP nor FP; a Van GT missed is no FN.
  {
    std::vector<KittiEvalFrame> frames = perfect(45);
    frames[1].gt.push_back(car(0, 70, 60, "Van"));
    frames[1].detections.push_back(scored(car(0, 70), 0.9999));
    frames[1].gt.push_back(car(3, 75, 60, "Van"));
    const KittiApEntry e = entry(evaluate_kitti(frames, p), "Car", KittiMetric::box3d, 0);
    EXPECT_EQ(e.valid_gt, 45);
    EXPECT_NEAR(e.ap_r40, 100.0, 1e-9);
    // The same detection on a Truck GT (not a neighbour) is a false positive.
    frames[1].gt[frames[1].gt.size() - 2].type = "Truck";
    EXPECT_LT(entry(evaluate_kitti(frames, p), "Car", KittiMetric::box3d, 0).ap_r40, 100.0);
  }
  // A detection inside a DontCare region is no false positive in 2-D; in 3-D it is.
  {
    std::vector<KittiEvalFrame> frames = perfect(45);
    KittiObject region;
    region.type = "DontCare";
    region.bbox = {900, 90, 1000, 200};
    frames[2].gt.push_back(region);
    KittiObject inside = scored(car(0, 90), 0.99999);
    inside.bbox = {910, 100, 990, 190};
    frames[2].detections.push_back(inside);
    const auto all = evaluate_kitti(frames, p);
    EXPECT_NEAR(entry(all, "Car", KittiMetric::image, 0).ap_r40, 100.0, 1e-9);
    EXPECT_LT(entry(all, "Car", KittiMetric::box3d, 0).ap_r40, 100.0);
  }
  // Difficulty: an occluded (2) car counts for hard only; a missed one lowers hard AP alone.
  {
    std::vector<KittiEvalFrame> frames = perfect(45);
    KittiObject hidden = car(0, 100);
    hidden.occlusion = 2;
    frames[3].gt.push_back(hidden);
    const auto all = evaluate_kitti(frames, p);
    EXPECT_EQ(entry(all, "Car", KittiMetric::box3d, 0).valid_gt, 45);
    EXPECT_EQ(entry(all, "Car", KittiMetric::box3d, 1).valid_gt, 45);
    EXPECT_EQ(entry(all, "Car", KittiMetric::box3d, 2).valid_gt, 46);
    EXPECT_NEAR(entry(all, "Car", KittiMetric::box3d, 1).ap_r40, 100.0, 1e-9);
    EXPECT_LT(entry(all, "Car", KittiMetric::box3d, 2).ap_r40, 100.0);
  }
}

TEST(KittiAp, FoldersAndBadInput) {
  test::TempDir tmp;
  const auto gt = tmp / "label_2", pred = tmp / "pred";
  data::write_kitti_label(gt / "000000.txt", {car(0, 20), car(4, 25)});
  data::write_kitti_label(gt / "000001.txt", {car(-4, 30)});
  data::write_kitti_label(pred / "000000.txt", {scored(car(0, 20), 0.8)});
  auto frames = read_kitti_eval_frames(gt, pred);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].id, "000000");
  EXPECT_EQ(frames[0].detections.size(), 1u);
  EXPECT_TRUE(frames[1].detections.empty());  // no prediction file: no detections
  // An image set picks frames; an id without GT is an error.
  write_file_atomic(tmp / "val.txt", "000001\n\n");
  EXPECT_EQ(read_kitti_eval_frames(gt, pred, read_kitti_image_set(tmp / "val.txt")).size(), 1u);
  test::expect_psa_error([&] { read_kitti_eval_frames(gt, pred, {"000007"}); }, {"000007", "no GT file"});
  write_file_atomic(tmp / "bad.txt", "000001\n../x\n");
  test::expect_psa_error([&] { read_kitti_image_set(tmp / "bad.txt"); }, {"bad.txt", "line 2", "'../x'"});
  // A prediction without a score, a prediction for a frame without GT.
  data::write_kitti_label(pred / "000001.txt", {car(-4, 30)});
  test::expect_psa_error([&] { read_kitti_eval_frames(gt, pred); }, {"pred/000001.txt", "needs a score"});
  data::write_kitti_label(pred / "000001.txt", {});
  data::write_kitti_label(pred / "000009.txt", {scored(car(0, 20), 0.5)});
  test::expect_psa_error([&] { read_kitti_eval_frames(gt, pred); }, {"000009.txt", "no GT file"});
  test::expect_psa_error([&] { read_kitti_eval_frames(tmp / "nope", pred); }, {"nope", "does not exist"});
  // Parameters and unscored detections given directly.
  KittiEvalParams p;
  p.classes.clear();
  EXPECT_THROW(evaluate_kitti({}, p), UsageError);
  p = {};
  p.overlaps["Car"][0][2] = 1.0;
  EXPECT_THROW(evaluate_kitti({}, p), UsageError);
  test::expect_psa_error([] { evaluate_kitti({{"f7", {car(0, 20)}, {car(0, 20)}}}); }, {"f7", "no score"});
  // The printed table has the devkit's lines.
  const std::string table = format_kitti_table(evaluate_kitti(perfect(41)));
  EXPECT_NE(table.find("Car AP@0.70, 0.70, 0.70"), std::string::npos) << table;
  EXPECT_NE(table.find("3d    AP R40: 100.0000, 100.0000, 100.0000"), std::string::npos) << table;
  EXPECT_NE(table.find("Pedestrian AP@0.50, 0.25, 0.25"), std::string::npos) << table;
}

}  // namespace
}  // namespace psa::trainer::det
