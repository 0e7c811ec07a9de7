#include "psa/trainer/seg/confusion_matrix.hpp"

#include <cmath>
#include <cstdio>
#include <limits>

#include <nlohmann/json.hpp>

#include "psa/common/error.hpp"

namespace psa::trainer::seg {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void check_names(const std::vector<std::string>& names, int num_classes) {
  if (names.size() != static_cast<std::size_t>(num_classes))
    throw Error("class_names has " + std::to_string(names.size()) + " entries, the confusion matrix has " +
                std::to_string(num_classes) + " classes");
}

}  // namespace

ConfusionMatrix::ConfusionMatrix(int num_classes, int ignore_class) : num_classes_(num_classes), ignore_class_(ignore_class) {
  if (num_classes < 1) throw UsageError("confusion matrix needs >= 1 class, got " + std::to_string(num_classes));
  if (ignore_class < -1 || ignore_class >= num_classes)
    throw UsageError("ignore class " + std::to_string(ignore_class) + " is outside -1.." + std::to_string(num_classes - 1));
  counts_.assign(static_cast<std::size_t>(num_classes) * static_cast<std::size_t>(num_classes), 0);
}

std::size_t ConfusionMatrix::at(int ground_truth, int prediction) const {
  return static_cast<std::size_t>(ground_truth) * static_cast<std::size_t>(num_classes_) + static_cast<std::size_t>(prediction);
}

void ConfusionMatrix::add(std::span<const std::uint16_t> ground_truth, std::span<const std::uint16_t> prediction) {
  if (ground_truth.size() != prediction.size())
    throw Error("prediction has " + std::to_string(prediction.size()) + " entries, ground truth has " + std::to_string(ground_truth.size()));
  for (std::size_t i = 0; i < ground_truth.size(); ++i) {
    const int g = ground_truth[i], p = prediction[i];
    if (g >= num_classes_ || p >= num_classes_)
      throw Error("point " + std::to_string(i) + ": class " + std::to_string(g >= num_classes_ ? g : p) + " (" +
                  (g >= num_classes_ ? "ground truth" : "prediction") + ") is outside 0.." + std::to_string(num_classes_ - 1));
    if (g == ignore_class_) continue;
    ++counts_[at(g, p)];
  }
}

void ConfusionMatrix::add(int ground_truth, int prediction, std::uint64_t count) {
  if (ground_truth < 0 || ground_truth >= num_classes_ || prediction < 0 || prediction >= num_classes_)
    throw Error("class pair (" + std::to_string(ground_truth) + ", " + std::to_string(prediction) + ") is outside 0.." +
                std::to_string(num_classes_ - 1));
  if (ground_truth == ignore_class_) return;
  counts_[at(ground_truth, prediction)] += count;
}

void ConfusionMatrix::merge(const ConfusionMatrix& other) {
  if (other.num_classes_ != num_classes_ || other.ignore_class_ != ignore_class_)
    throw Error("cannot merge a " + std::to_string(other.num_classes_) + "-class matrix (ignore " + std::to_string(other.ignore_class_) +
                ") into a " + std::to_string(num_classes_) + "-class one (ignore " + std::to_string(ignore_class_) + ")");
  for (std::size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
}

std::uint64_t ConfusionMatrix::count(int ground_truth, int prediction) const {
  if (ground_truth < 0 || ground_truth >= num_classes_ || prediction < 0 || prediction >= num_classes_)
    throw Error("class pair (" + std::to_string(ground_truth) + ", " + std::to_string(prediction) + ") is outside 0.." +
                std::to_string(num_classes_ - 1));
  return counts_[at(ground_truth, prediction)];
}

std::uint64_t ConfusionMatrix::total() const {
  std::uint64_t sum = 0;
  for (std::uint64_t c : counts_) sum += c;
  return sum;
}

std::vector<double> ConfusionMatrix::iou() const {
  std::vector<double> out(static_cast<std::size_t>(num_classes_), kNaN);
  for (int c = 0; c < num_classes_; ++c) {
    if (c == ignore_class_) continue;
    std::uint64_t tp = counts_[at(c, c)], row = 0, column = 0;
    for (int k = 0; k < num_classes_; ++k) {
      row += counts_[at(c, k)];     // every point of ground-truth class c
      column += counts_[at(k, c)];  // every point predicted as c (ignored ground truth is never stored)
    }
    const std::uint64_t union_count = row + column - tp;
    if (union_count > 0) out[static_cast<std::size_t>(c)] = static_cast<double>(tp) / static_cast<double>(union_count);
  }
  return out;
}

double ConfusionMatrix::mean_iou() const {
  double sum = 0;
  int n = 0;
  for (double v : iou())
    if (!std::isnan(v)) sum += v, ++n;
  return n > 0 ? sum / n : kNaN;
}

double ConfusionMatrix::mean_iou_all_classes() const {
  if (total() == 0) return kNaN;
  double sum = 0;
  int n = 0;
  const std::vector<double> ious = iou();
  for (int c = 0; c < num_classes_; ++c) {
    if (c == ignore_class_) continue;
    const double v = ious[static_cast<std::size_t>(c)];
    sum += std::isnan(v) ? 0.0 : v;
    ++n;
  }
  return n > 0 ? sum / n : kNaN;
}

double ConfusionMatrix::accuracy() const {
  const std::uint64_t all = total();
  if (all == 0) return kNaN;
  std::uint64_t correct = 0;
  for (int c = 0; c < num_classes_; ++c) correct += counts_[at(c, c)];
  return static_cast<double>(correct) / static_cast<double>(all);
}

std::string ConfusionMatrix::to_text(const std::vector<std::string>& class_names) const {
  check_names(class_names, num_classes_);
  const std::vector<double> ious = iou();
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "%-4s %-20s %12s %8s\n", "id", "class", "gt points", "IoU %");
  out += line;
  for (int c = 0; c < num_classes_; ++c) {
    std::uint64_t row = 0;
    for (int k = 0; k < num_classes_; ++k) row += counts_[at(c, k)];
    const double v = ious[static_cast<std::size_t>(c)];
    if (std::isnan(v))
      std::snprintf(line, sizeof line, "%-4d %-20s %12llu %8s\n", c, class_names[static_cast<std::size_t>(c)].c_str(),
                    static_cast<unsigned long long>(row), c == ignore_class_ ? "ignored" : "-");
    else
      std::snprintf(line, sizeof line, "%-4d %-20s %12llu %8.2f\n", c, class_names[static_cast<std::size_t>(c)].c_str(),
                    static_cast<unsigned long long>(row), 100.0 * v);
    out += line;
  }
  std::snprintf(line, sizeof line, "mIoU %.2f %%  accuracy %.2f %%  points %llu\n", 100.0 * mean_iou(), 100.0 * accuracy(),
                static_cast<unsigned long long>(total()));
  out += line;
  std::snprintf(line, sizeof line, "mIoU over all %d classes (SemanticKITTI convention, absent classes as 0) %.2f %%\n",
                num_classes_ - (ignore_class_ >= 0 && ignore_class_ < num_classes_ ? 1 : 0), 100.0 * mean_iou_all_classes());
  out += line;
  out += "confusion matrix (rows ground truth, columns prediction):\n";
  for (int g = 0; g < num_classes_; ++g) {
    std::snprintf(line, sizeof line, "%3d:", g);
    out += line;
    for (int p = 0; p < num_classes_; ++p) {
      std::snprintf(line, sizeof line, " %llu", static_cast<unsigned long long>(counts_[at(g, p)]));
      out += line;
    }
    out += '\n';
  }
  return out;
}

std::string ConfusionMatrix::to_json(const std::vector<std::string>& class_names) const {
  check_names(class_names, num_classes_);
  auto number_or_null = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
  nlohmann::json j;
  j["classes"] = class_names;
  j["ignore_class"] = ignore_class_;
  j["points"] = total();
  j["miou"] = number_or_null(mean_iou());
  j["miou_all_classes"] = number_or_null(mean_iou_all_classes());
  j["accuracy"] = number_or_null(accuracy());
  nlohmann::json ious = nlohmann::json::array();
  for (double v : iou()) ious.push_back(number_or_null(v));
  j["iou"] = ious;
  nlohmann::json matrix = nlohmann::json::array();
  for (int g = 0; g < num_classes_; ++g) {
    nlohmann::json row = nlohmann::json::array();
    for (int p = 0; p < num_classes_; ++p) row.push_back(counts_[at(g, p)]);
    matrix.push_back(row);
  }
  j["matrix"] = matrix;
  return j.dump(1) + "\n";
}

}  // namespace psa::trainer::seg
