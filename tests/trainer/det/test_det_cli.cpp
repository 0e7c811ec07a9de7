// psa-eval --task detection end to end: label_2 folders in, metrics.json / ap.txt out, the devkit's table on stdout,
// and its errors (missing options, a prediction without GT, a prediction without a score).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/data/kitti_object.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::tool;

psa::data::KittiObject object(const char* type, double x, double z, double score = -1) {
  psa::data::KittiObject o;
  o.type = type;
  o.bbox = {100 * x + 500, 100, 100 * x + 560, 170};
  o.h = 1.5;
  o.w = 1.6;
  o.l = 4.0;
  o.x = x;
  o.y = 1.6;
  o.z = z;
  if (score >= 0) o.score = score;
  return o;
}

TEST(DetectionEvalCli, ScoresLabelFolders) {
  psa::test::TempDir tmp;
  const fs::path gt = tmp / "training" / "label_2", pred = tmp / "pred", out = tmp / "out";
  // 50 cars over 10 frames, all detected; one pedestrian, missed; one false car.
  for (int f = 0; f < 10; ++f) {
    std::vector<psa::data::KittiObject> truth, found;
    for (int k = 0; k < 5; ++k) {
      truth.push_back(object("Car", -8.0 + 4 * k, 20 + f));
      found.push_back(object("Car", -8.0 + 4 * k, 20 + f, 0.9 - 0.01 * (5 * f + k)));
    }
    if (f == 0) truth.push_back(object("Pedestrian", 0, 10));
    if (f == 1) found.push_back(object("Car", 0, 60, 0.05));
    char name[16];
    std::snprintf(name, sizeof name, "%06d.txt", f);
    psa::data::write_kitti_label(gt / name, truth);
    psa::data::write_kitti_label(pred / name, found);
  }
  const std::string base = tool("psa-eval") + " --task detection --gt " + (tmp / "training").string() + " --pred " + pred.string() + " --out " + out.string();
  auto r = run_command(base);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Car AP@0.70, 0.70, 0.70 (valid GT easy/moderate/hard: 50/50/50)"), std::string::npos) << r.out;
  // The false car scores lowest: it comes after every true positive, so the curve stays at precision 1.
  EXPECT_NE(r.out.find("3d    AP R40: 100.0000, 100.0000, 100.0000"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Pedestrian AP@0.50, 0.50, 0.50 (valid GT easy/moderate/hard: 1/1/1)"), std::string::npos) << r.out;
  EXPECT_EQ(psa::read_file(out / "ap.txt"), r.out);
  const auto metrics = nlohmann::json::parse(psa::read_file(out / "metrics.json"));
  EXPECT_EQ(metrics["frames"], 10);
  EXPECT_EQ(metrics["entries"].size(), 3u * 2 * 3 * 3);
  EXPECT_EQ(metrics["entries"][0]["class"], "Car");
  EXPECT_EQ(metrics["entries"][0]["precision"].size(), 41u);

  // An image set and a class list.
  psa::write_file_atomic(tmp / "val.txt", "000000\n000001\n");
  r = run_command(base + " --frames " + (tmp / "val.txt").string() + " --classes Car");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("valid GT easy/moderate/hard: 10/10/10"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("Pedestrian"), std::string::npos);

  // Errors: usage (exit 2) and bad input naming the file (exit 1).
  EXPECT_EQ(run_command(tool("psa-eval") + " --task detection --out " + out.string()).exit_code, 2);
  EXPECT_EQ(run_command(tool("psa-eval") + " --out " + out.string()).exit_code, 2);  // segmentation needs --model
  psa::data::write_kitti_label(pred / "000042.txt", {object("Car", 0, 20, 0.5)});
  r = run_command(base);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("000042.txt"), std::string::npos) << r.err;
  fs::remove(pred / "000042.txt");
  psa::write_file_atomic(pred / "000003.txt", "Car 0 0 0 1 2 3 4 1.5 1.6 4 0 1.6 20 0\n");
  r = run_command(base);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("000003.txt"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("score"), std::string::npos) << r.err;
  psa::write_file_atomic(pred / "000003.txt", "Car 0 0 0 1 2 3 4 1.5 1.6 4 0 1.6 20\n");
  r = run_command(base);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("000003.txt"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 1"), std::string::npos) << r.err;
}

// The two real KITTI training frames with their own labels as predictions: one valid pedestrian and one valid truck
// (moderate), so R40 is 0 and R11 9.09 although every object is found (the count-based thresholds).
TEST(DetectionEvalCli, RealFramesWithOneObjectPerClass) {
  PSA_REQUIRE_REAL_FRAME(label, "kitti_object/training/label_2/000000.txt");
  const fs::path training = label.parent_path().parent_path();
  psa::test::TempDir tmp;
  for (const char* id : {"000000", "000001"}) {
    auto objects = psa::data::read_kitti_label(training / "label_2" / (std::string(id) + ".txt"));
    std::vector<psa::data::KittiObject> scored;
    for (auto o : objects)
      if (o.type != "DontCare") {
        o.score = 0.9;
        scored.push_back(o);
      }
    psa::data::write_kitti_label(tmp / "pred" / (std::string(id) + ".txt"), scored);
  }
  const auto r = run_command(tool("psa-eval") + " --task detection --gt " + training.string() + " --pred " + (tmp / "pred").string() +
                             " --out " + (tmp / "out").string() + " --classes Pedestrian,Truck");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Pedestrian AP@0.50, 0.50, 0.50 (valid GT easy/moderate/hard: 1/1/1)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("3d    AP R11: 9.0909, 9.0909, 9.0909"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("3d    AP R40: 0.0000, 0.0000, 0.0000"), std::string::npos) << r.out;
  // The truck's 2-D box is 33 px tall: too small for easy (40), valid for moderate and hard.
  EXPECT_NE(r.out.find("Truck AP@0.70, 0.70, 0.70 (valid GT easy/moderate/hard: 0/1/1)"), std::string::npos) << r.out;
}

// psa-synth --kitti, then its own GT (distinct scores) scored by psa-eval: every placed threshold has precision 1,
// and the AP is what the count-based thresholds allow for that many valid objects. 30 scenes x 4 frames hold at
// least 41 valid objects of each class and difficulty (seed 11), so every such entry is 100.
TEST(DetectionEvalCli, SyntheticKittiLayoutScoresItsOwnGt) {
  psa::test::TempDir tmp;
  auto r = run_command(tool("psa-synth") + " -q --kitti --sequences 30 --frames 4 --seed 11 --out " + (tmp / "synth").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path training = tmp / "synth" / "kitti" / "training";
  int k = 0;
  for (const auto& entry : fs::directory_iterator(training / "label_2")) {
    std::vector<psa::data::KittiObject> scored;
    for (auto o : psa::data::read_kitti_label(entry.path()))
      if (o.type != "DontCare") {
        o.score = 1.0 - 0.001 * k++;
        scored.push_back(o);
      }
    psa::data::write_kitti_label(tmp / "pred" / entry.path().filename(), scored);
  }
  r = run_command(tool("psa-eval") + " -q --task detection --gt " + training.string() + " --frames " +
                  (tmp / "synth" / "kitti" / "ImageSets" / "train.txt").string() + " --pred " + (tmp / "pred").string() + " --out " +
                  (tmp / "out").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto metrics = nlohmann::json::parse(psa::read_file(tmp / "out" / "metrics.json"));
  EXPECT_EQ(metrics["frames"], 120);
  int checked = 0, full = 0;
  for (const auto& e : metrics["entries"]) {
    const auto valid = e["valid_gt"].get<std::int64_t>();
    if (valid == 0) continue;
    const std::int64_t placed = std::min<std::int64_t>(valid, 41);
    EXPECT_EQ(e["thresholds"].get<std::int64_t>(), placed) << e["class"] << " " << e["metric"] << " " << e["difficulty"];
    EXPECT_NEAR(e["ap_r40"].get<double>(), 100.0 * static_cast<double>(placed - 1) / 40.0, 1e-9) << e["class"] << " " << e["metric"];
    for (std::int64_t t = 0; t < placed; ++t) EXPECT_EQ(e["precision"][static_cast<std::size_t>(t)].get<double>(), 1.0);
    ++checked;
    if (valid >= 41) {
      EXPECT_EQ(e["ap_r40"].get<double>(), 100.0);
      EXPECT_EQ(e["ap_r11"].get<double>(), 100.0);
      ++full;
    }
  }
  EXPECT_EQ(checked, 3 * 2 * 3 * 3);  // Car, Pedestrian, Cyclist: every metric, difficulty and overlap set
  EXPECT_EQ(full, checked);
}

}  // namespace
