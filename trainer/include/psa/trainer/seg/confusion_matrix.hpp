#pragma once
// Confusion matrix of semantic segmentation and the metrics derived from it (per-class IoU, mIoU, accuracy).
// Plain C++ so evaluation, tests and the plot tool's JSON share one definition.
//
// Conventions (docs/finetune.md): rows are ground truth, columns predictions. Points whose ground truth is the
// ignore class are never counted. A prediction of the ignore class on a labelled point counts as a miss (a false
// negative of the true class). IoU_c = TP / (TP + FP + FN); a class with TP + FP + FN = 0 (absent from the ground
// truth and never predicted) has no IoU (NaN) and is left out of the mean, as is the ignore class. A class that is
// absent from the ground truth but predicted somewhere has IoU 0 and counts.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace psa::trainer::seg {

class ConfusionMatrix {
 public:
  // `ignore_class` in [0, num_classes), or -1 for none. Throws psa::UsageError for num_classes < 1.
  ConfusionMatrix(int num_classes, int ignore_class);

  // Counts one (ground truth, prediction) pair per point. Throws psa::Error when the spans differ in length or a
  // value is >= num_classes (the message carries the index and value).
  void add(std::span<const std::uint16_t> ground_truth, std::span<const std::uint16_t> prediction);
  void add(int ground_truth, int prediction, std::uint64_t count = 1);
  // Adds another matrix of the same shape and ignore class.
  void merge(const ConfusionMatrix& other);

  int num_classes() const { return num_classes_; }
  int ignore_class() const { return ignore_class_; }
  std::uint64_t count(int ground_truth, int prediction) const;
  // Points counted (ground truth not ignored).
  std::uint64_t total() const;

  // Per class (num_classes entries): TP / (TP + FP + FN), NaN for the ignore class and for classes with no
  // ground-truth point and no prediction.
  std::vector<double> iou() const;
  // Mean of the IoUs that are not NaN; NaN when there is none (nothing counted).
  double mean_iou() const;
  // The official SemanticKITTI convention (semantic-kitti-api): the mean over every class but the ignore class,
  // a class without ground truth or predictions counting as 0; NaN when nothing was counted. Equals mean_iou()
  // when every class occurs; lower otherwise.
  double mean_iou_all_classes() const;
  // Share of counted points predicted correctly; NaN when nothing was counted.
  double accuracy() const;

  // Fixed-width text: per-class IoU table, mIoU, then the matrix. `class_names` must have num_classes entries.
  std::string to_text(const std::vector<std::string>& class_names) const;
  // {"classes": [...], "ignore_class": i, "points": n, "miou": m, "miou_all_classes": o, "accuracy": a, "iou": [.. null ..],
  //  "matrix": [[row of ground-truth class 0], ...]} (NaN written as null).
  std::string to_json(const std::vector<std::string>& class_names) const;

 private:
  std::size_t at(int ground_truth, int prediction) const;
  int num_classes_;
  int ignore_class_;
  std::vector<std::uint64_t> counts_;  // num_classes^2, row-major by ground truth
};

}  // namespace psa::trainer::seg
