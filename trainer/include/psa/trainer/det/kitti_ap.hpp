#pragma once
// KITTI 3D object detection metrics, as the official devkit and its Python port (OpenPCDet's
// kitti_object_eval_python) compute them, so our numbers sit beside published ones:
//   - per class, per difficulty (easy, moderate, hard from the GT's 2-D box height, occlusion and truncation) and
//     per metric (image 2-D box, bird's-eye view, 3-D), at the strict (Car 0.7, Pedestrian/Cyclist 0.5) and the loose
//     (bev/3d: Car 0.5, Pedestrian/Cyclist 0.25) overlap thresholds;
//   - GT of a neighbour class (Van for Car, Person_sitting for Pedestrian) and GT too hard for the difficulty are
//     ignored: a detection on them is neither a true nor a false positive; detections lower than the difficulty's
//     minimum height are ignored likewise; detections inside a DontCare region (2-D metric only) are not false
//     positives;
//   - the score thresholds are placed by detection count: the true-positive scores, sorted, are sampled where the
//     recall (matches / valid GT) passes each of 40 steps of 1/40, so fewer than 41 valid GT objects give fewer than
//     41 thresholds and even perfect detections score below 100 (one GT object: R40 = 0, R11 = 9.09);
//   - precision is made monotone from the right; AP R40 is the mean of precision at sample points 1..40 (recall 0
//     excluded), AP R11 at points 0, 4, ..., 40.
// Overlap is IoU, strictly greater than the threshold to match. Orientation similarity (AOS) is not computed.
#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "psa/data/kitti_object.hpp"

namespace psa::trainer::det {

enum class KittiMetric { image, bev, box3d };
const char* to_string(KittiMetric metric);  // "image", "bev", "3d"
inline constexpr int kKittiDifficulties = 3;  // easy, moderate, hard
const char* kitti_difficulty_name(int difficulty);

// Overlap thresholds of one class for the image, bev and 3d metrics.
using KittiOverlaps = std::array<double, 3>;

struct KittiEvalParams {
  std::vector<std::string> classes = {"Car", "Pedestrian", "Cyclist"};  // evaluated classes, KITTI type names
  std::array<double, 3> min_height = {40, 25, 25};        // px: GT at or below is ignored, a detection below is ignored
  std::array<int, 3> max_occlusion = {0, 1, 2};           // GT more occluded is ignored
  std::array<double, 3> max_truncation = {0.15, 0.3, 0.5};  // GT more truncated is ignored
  int sample_points = 41;  // recall sample points of the precision curve (the devkit's 41: R40 uses 1..40)
  // Per class: the strict and the loose thresholds (the devkit's two tables); classes not listed use Car's.
  std::map<std::string, std::array<KittiOverlaps, 2>> overlaps = {
      {"Car", {KittiOverlaps{0.7, 0.7, 0.7}, KittiOverlaps{0.7, 0.5, 0.5}}},
      {"Pedestrian", {KittiOverlaps{0.5, 0.5, 0.5}, KittiOverlaps{0.5, 0.25, 0.25}}},
      {"Cyclist", {KittiOverlaps{0.5, 0.5, 0.5}, KittiOverlaps{0.5, 0.25, 0.25}}},
      {"Van", {KittiOverlaps{0.7, 0.7, 0.7}, KittiOverlaps{0.7, 0.5, 0.5}}},
      {"Person_sitting", {KittiOverlaps{0.5, 0.5, 0.5}, KittiOverlaps{0.5, 0.25, 0.25}}},
      {"Truck", {KittiOverlaps{0.7, 0.7, 0.7}, KittiOverlaps{0.5, 0.5, 0.5}}},
  };
  // GT of the neighbour class is ignored for the class (the devkit's Van for Car, Person_sitting for Pedestrian).
  std::map<std::string, std::string> neighbour = {{"Car", "Van"}, {"Pedestrian", "Person_sitting"}};

  void validate() const;  // psa::UsageError naming the field
};

// One frame: its GT objects (label_2, DontCare included) and its detections (label_2 with scores).
struct KittiEvalFrame {
  std::string id;
  std::vector<data::KittiObject> gt;
  std::vector<data::KittiObject> detections;
};

struct KittiApEntry {
  std::string cls;
  KittiMetric metric = KittiMetric::box3d;
  int difficulty = 1;          // 0 easy, 1 moderate, 2 hard
  int overlap_set = 0;         // 0 strict, 1 loose
  double min_overlap = 0;      // the IoU a match must exceed
  double ap_r40 = 0;           // percent
  double ap_r11 = 0;           // percent
  std::int64_t valid_gt = 0;   // GT objects that count for this class and difficulty
  std::int64_t thresholds = 0; // score thresholds placed (at most sample_points)
  std::vector<double> precision;  // sample_points values, monotone from the right
  std::vector<double> recall;     // sample_points values
};

// The full table: every class x metric x difficulty x overlap set. Throws psa::UsageError for invalid params and
// psa::Error naming the frame for a detection without a score.
std::vector<KittiApEntry> evaluate_kitti(const std::vector<KittiEvalFrame>& frames, const KittiEvalParams& params = {});

// Reads GT and prediction label_2 folders. `ids` empty = every GT file (NNNNNN.txt); a missing prediction file is a
// frame without detections. A prediction file for a frame that has no GT file is an error naming the file, and so is
// an id in `ids` without a GT file.
std::vector<KittiEvalFrame> read_kitti_eval_frames(const std::filesystem::path& gt_dir, const std::filesystem::path& prediction_dir,
                                                   const std::vector<std::string>& ids = {});

// Frame ids of a KITTI ImageSets file (one id per line, blank lines ignored); psa::Error naming the file and line for
// an id that is not a plain file stem.
std::vector<std::string> read_kitti_image_set(const std::filesystem::path& path);

// Every entry as JSON: {"entries": [{"class", "metric", "difficulty", "overlap_set" ("strict"|"loose"), "min_overlap",
// "ap_r40", "ap_r11", "valid_gt", "thresholds", "precision", "recall"}, ...], "frames": n}.
std::string kitti_entries_to_json(const std::vector<KittiApEntry>& entries, std::size_t frames);

// psa-eval --task detection: GT folder `gt` (label_2, or a split folder holding label_2/), predictions `pred`, frames
// of the ImageSets file `frames_file` (empty = every GT file); writes OUT/metrics.json and OUT/ap.txt and returns
// the table.
std::string evaluate_kitti_folders(const std::filesystem::path& gt, const std::filesystem::path& pred, const std::filesystem::path& frames_file,
                                   const KittiEvalParams& params, const std::filesystem::path& out);

// The table as the devkit prints it: one block per class and overlap set, lines "bbox/bev/3d AP: easy, moderate,
// hard" for R11 and R40.
std::string format_kitti_table(const std::vector<KittiApEntry>& entries);

}  // namespace psa::trainer::det
