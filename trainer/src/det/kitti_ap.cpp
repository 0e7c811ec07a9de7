#include "psa/trainer/det/kitti_ap.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <system_error>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/common/box_overlap.hpp"
#include "psa/common/error.hpp"

namespace psa::trainer::det {
namespace {

namespace fs = std::filesystem;
using data::KittiObject;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// The object as an upright Box3D in a frame whose ground plane is the camera's (x, z) and whose up is -y: BEV and
// 3-D overlaps do not depend on the frame, and this one needs no calibration.
Box3D camera_box(const KittiObject& o) {
  Box3D b;
  b.cx = o.x;
  b.cy = o.z;
  b.cz = -o.y + 0.5 * o.h;  // the box spans y in [y - h, y], i.e. up in [-y, -y + h]
  b.l = o.l;
  b.w = o.w;
  b.h = o.h;
  b.yaw = -o.rotation_y;  // camera corner x' = c x + s z, z' = -s x + c z is a turn by -rotation_y in (x, z)
  return b;
}

double box_area(const std::array<double, 4>& b) { return (b[2] - b[0]) * (b[3] - b[1]); }

double intersection_area(const std::array<double, 4>& a, const std::array<double, 4>& b) {
  const double iw = std::min(a[2], b[2]) - std::max(a[0], b[0]), ih = std::min(a[3], b[3]) - std::max(a[1], b[1]);
  return iw > 0 && ih > 0 ? iw * ih : 0.0;
}

double image_iou(const std::array<double, 4>& a, const std::array<double, 4>& b) {
  const double inter = intersection_area(a, b);
  return inter > 0 ? inter / (box_area(a) + box_area(b) - inter) : 0.0;
}

// Overlap of every detection with every GT object of one frame, [detection][gt].
using OverlapMatrix = std::vector<std::vector<double>>;

OverlapMatrix overlaps_of(const KittiEvalFrame& f, KittiMetric metric) {
  OverlapMatrix m(f.detections.size(), std::vector<double>(f.gt.size(), 0.0));
  for (std::size_t j = 0; j < f.detections.size(); ++j)
    for (std::size_t i = 0; i < f.gt.size(); ++i) {
      const KittiObject& d = f.detections[j];
      const KittiObject& g = f.gt[i];
      if (metric == KittiMetric::image) m[j][i] = image_iou(d.bbox, g.bbox);
      else if (metric == KittiMetric::bev) m[j][i] = bev_iou(camera_box(d), camera_box(g));
      else m[j][i] = box_iou_3d(camera_box(d), camera_box(g));
    }
  return m;
}

// Who counts for one class and difficulty in one frame: 0 counts, 1 ignored (neighbour class, too hard, too small),
// -1 another class.
struct FrameRoles {
  std::vector<int> gt, detection;
  std::vector<std::array<double, 4>> dont_care;
  std::int64_t valid_gt = 0;
};

FrameRoles roles_of(const KittiEvalFrame& f, const std::string& cls, const std::string& neighbour, int difficulty, const KittiEvalParams& p) {
  FrameRoles r;
  const std::string target = lower(cls), near = lower(neighbour);
  const auto d = static_cast<std::size_t>(difficulty);
  for (const KittiObject& g : f.gt) {
    const std::string name = lower(g.type);
    const int kind = name == target ? 1 : (!near.empty() && name == near ? 0 : -1);
    const bool too_hard = g.occlusion > p.max_occlusion[d] || g.truncation > p.max_truncation[d] || g.bbox_height() <= p.min_height[d];
    if (kind == 1 && !too_hard) {
      r.gt.push_back(0);
      ++r.valid_gt;
    } else if (kind == 0 || (kind == 1 && too_hard)) {
      r.gt.push_back(1);
    } else {
      r.gt.push_back(-1);
    }
    if (g.type == "DontCare") r.dont_care.push_back(g.bbox);
  }
  for (const KittiObject& det : f.detections) {
    if (std::abs(det.bbox_height()) < p.min_height[d]) r.detection.push_back(1);
    else r.detection.push_back(lower(det.type) == target ? 0 : -1);
  }
  return r;
}

struct Counts {
  std::int64_t tp = 0, fp = 0, fn = 0;
};

// The devkit's per-frame matching. Without compute_fp (the threshold pass) each GT takes its highest-scoring
// overlapping detection and the true positives' scores are collected; with it (the precision pass) each GT takes
// the overlapping counted detection of greatest overlap, or else an ignored one, and detections below `threshold`
// are left out.
Counts match_frame(const KittiEvalFrame& f, const OverlapMatrix& overlaps, const FrameRoles& roles, KittiMetric metric, double min_overlap,
                   double threshold, bool compute_fp, std::vector<double>* tp_scores) {
  constexpr double kNone = -1e7;
  const std::size_t n_det = f.detections.size();
  std::vector<bool> assigned(n_det, false), below(n_det, false);
  if (compute_fp)
    for (std::size_t j = 0; j < n_det; ++j) below[j] = *f.detections[j].score < threshold;
  Counts c;
  for (std::size_t i = 0; i < f.gt.size(); ++i) {
    if (roles.gt[i] == -1) continue;
    std::int64_t best = -1;
    double chosen = kNone, best_overlap = 0;
    bool chose_ignored = false;
    for (std::size_t j = 0; j < n_det; ++j) {
      if (roles.detection[j] == -1 || assigned[j] || below[j]) continue;
      const double overlap = overlaps[j][i];
      if (!(overlap > min_overlap)) continue;
      const double score = *f.detections[j].score;
      if (!compute_fp) {
        if (score > chosen) {
          best = static_cast<std::int64_t>(j);
          chosen = score;
        }
      } else if ((overlap > best_overlap || chose_ignored) && roles.detection[j] == 0) {
        best_overlap = overlap;
        best = static_cast<std::int64_t>(j);
        chosen = 1;
        chose_ignored = false;
      } else if (chosen == kNone && roles.detection[j] == 1) {
        best = static_cast<std::int64_t>(j);
        chosen = 1;
        chose_ignored = true;
      }
    }
    if (chosen == kNone) {
      if (roles.gt[i] == 0) ++c.fn;
    } else if (roles.gt[i] == 1 || roles.detection[static_cast<std::size_t>(best)] == 1) {
      assigned[static_cast<std::size_t>(best)] = true;  // matched to something that does not count: neither TP nor FP
    } else {
      ++c.tp;
      if (tp_scores) tp_scores->push_back(*f.detections[static_cast<std::size_t>(best)].score);
      assigned[static_cast<std::size_t>(best)] = true;
    }
  }
  if (compute_fp) {
    for (std::size_t j = 0; j < n_det; ++j)
      if (!assigned[j] && roles.detection[j] == 0 && !below[j]) ++c.fp;
    if (metric == KittiMetric::image) {
      // A detection mostly inside a DontCare region (its intersection over its own area) is no false positive.
      for (const auto& region : roles.dont_care)
        for (std::size_t j = 0; j < n_det; ++j) {
          if (assigned[j] || roles.detection[j] != 0 || below[j]) continue;
          const double area = box_area(f.detections[j].bbox);
          if (area > 0 && intersection_area(f.detections[j].bbox, region) / area > min_overlap) {
            assigned[j] = true;
            --c.fp;
          }
        }
    }
  }
  return c;
}

// Score thresholds from the true positives' scores: walking down the sorted scores, keep a score where the recall
// it reaches is closer to the next of the evenly spaced recall targets than the following score's would be.
std::vector<double> score_thresholds(std::vector<double> scores, std::int64_t valid_gt, int sample_points) {
  std::sort(scores.begin(), scores.end(), std::greater<>());
  std::vector<double> out;
  double target = 0;
  const double n = static_cast<double>(valid_gt);
  for (std::size_t i = 0; i < scores.size(); ++i) {
    const bool last = i + 1 == scores.size();
    const double left = static_cast<double>(i + 1) / n, right = last ? left : static_cast<double>(i + 2) / n;
    if (!last && (right - target) < (target - left)) continue;
    out.push_back(scores[i]);
    target += 1.0 / (sample_points - 1.0);
  }
  return out;
}

}  // namespace

const char* to_string(KittiMetric metric) {
  switch (metric) {
    case KittiMetric::image: return "image";
    case KittiMetric::bev: return "bev";
    case KittiMetric::box3d: return "3d";
  }
  return "?";
}

const char* kitti_difficulty_name(int difficulty) {
  static const char* names[] = {"easy", "moderate", "hard"};
  return difficulty >= 0 && difficulty < kKittiDifficulties ? names[difficulty] : "?";
}

void KittiEvalParams::validate() const {
  if (classes.empty()) throw UsageError("KITTI evaluation needs at least one class");
  if (sample_points < 2) throw UsageError("KITTI evaluation sample_points must be >= 2, got " + std::to_string(sample_points));
  for (const auto& [cls, sets] : overlaps)
    for (const auto& set : sets)
      for (const double t : set)
        if (!(t >= 0 && t < 1)) throw UsageError("KITTI overlap threshold of " + cls + " is " + std::to_string(t) + ", expected a value in [0, 1)");
}

std::vector<KittiApEntry> evaluate_kitti(const std::vector<KittiEvalFrame>& frames, const KittiEvalParams& params) {
  params.validate();
  for (const auto& f : frames)
    for (std::size_t j = 0; j < f.detections.size(); ++j)
      if (!f.detections[j].score)
        throw Error("detection " + std::to_string(j + 1) + " (" + f.detections[j].type + ") has no score (the 16th label_2 field)", {"", f.id});
  const KittiMetric metrics[] = {KittiMetric::image, KittiMetric::bev, KittiMetric::box3d};
  std::vector<std::array<OverlapMatrix, 3>> overlaps;
  overlaps.reserve(frames.size());
  for (const auto& f : frames) overlaps.push_back({overlaps_of(f, KittiMetric::image), overlaps_of(f, KittiMetric::bev), overlaps_of(f, KittiMetric::box3d)});

  std::vector<KittiApEntry> out;
  for (const std::string& cls : params.classes) {
    const auto table = params.overlaps.count(cls) ? params.overlaps.at(cls) : params.overlaps.at("Car");
    const std::string neighbour = params.neighbour.count(cls) ? params.neighbour.at(cls) : std::string();
    for (int set = 0; set < 2; ++set)
      for (int m = 0; m < 3; ++m)
        for (int d = 0; d < kKittiDifficulties; ++d) {
          KittiApEntry e;
          e.cls = cls;
          e.metric = metrics[m];
          e.difficulty = d;
          e.overlap_set = set;
          e.min_overlap = table[static_cast<std::size_t>(set)][static_cast<std::size_t>(m)];
          std::vector<FrameRoles> roles;
          std::vector<double> tp_scores;
          for (std::size_t k = 0; k < frames.size(); ++k) {
            roles.push_back(roles_of(frames[k], cls, neighbour, d, params));
            e.valid_gt += roles.back().valid_gt;
            match_frame(frames[k], overlaps[k][static_cast<std::size_t>(m)], roles.back(), e.metric, e.min_overlap, 0.0, false, &tp_scores);
          }
          const std::vector<double> thresholds = e.valid_gt > 0 ? score_thresholds(tp_scores, e.valid_gt, params.sample_points) : std::vector<double>{};
          e.thresholds = static_cast<std::int64_t>(thresholds.size());
          e.precision.assign(static_cast<std::size_t>(params.sample_points), 0.0);
          e.recall.assign(static_cast<std::size_t>(params.sample_points), 0.0);
          for (std::size_t t = 0; t < thresholds.size() && t < e.precision.size(); ++t) {
            Counts total;
            for (std::size_t k = 0; k < frames.size(); ++k) {
              const Counts c = match_frame(frames[k], overlaps[k][static_cast<std::size_t>(m)], roles[k], e.metric, e.min_overlap, thresholds[t], true, nullptr);
              total.tp += c.tp;
              total.fp += c.fp;
              total.fn += c.fn;
            }
            e.precision[t] = total.tp + total.fp > 0 ? static_cast<double>(total.tp) / static_cast<double>(total.tp + total.fp) : 0.0;
            e.recall[t] = total.tp + total.fn > 0 ? static_cast<double>(total.tp) / static_cast<double>(total.tp + total.fn) : 0.0;
          }
          for (std::size_t t = e.precision.size(); t-- > 1;) {
            e.precision[t - 1] = std::max(e.precision[t - 1], e.precision[t]);
            e.recall[t - 1] = std::max(e.recall[t - 1], e.recall[t]);
          }
          double r40 = 0, r11 = 0;
          for (std::size_t t = 1; t < e.precision.size(); ++t) r40 += e.precision[t];
          int r11_points = 0;
          for (std::size_t t = 0; t < e.precision.size(); t += 4) {
            r11 += e.precision[t];
            ++r11_points;
          }
          e.ap_r40 = 100.0 * r40 / static_cast<double>(e.precision.size() - 1);
          e.ap_r11 = 100.0 * r11 / r11_points;
          out.push_back(std::move(e));
        }
  }
  return out;
}

std::vector<std::string> read_kitti_image_set(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read the image set", {path.string(), ""});
  std::vector<std::string> ids;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
    const std::size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos) continue;
    const std::string id = line.substr(start);
    const bool plain = std::all_of(id.begin(), id.end(), [](unsigned char c) { return std::isalnum(c) || c == '_' || c == '-'; });
    if (!plain) throw Error("line " + std::to_string(number) + ": '" + id + "' is not a frame id (letters, digits, '_' or '-')", {path.string(), ""});
    ids.push_back(id);
  }
  return ids;
}

std::vector<KittiEvalFrame> read_kitti_eval_frames(const fs::path& gt_dir, const fs::path& prediction_dir, const std::vector<std::string>& ids) {
  std::error_code ec;
  if (!fs::is_directory(gt_dir, ec)) throw Error("the GT label folder does not exist", {gt_dir.string(), ""});
  if (!fs::is_directory(prediction_dir, ec)) throw Error("the prediction folder does not exist", {prediction_dir.string(), ""});
  std::set<std::string> gt_ids;
  for (const auto& entry : fs::directory_iterator(gt_dir))
    if (entry.is_regular_file() && entry.path().extension() == ".txt") gt_ids.insert(entry.path().stem().string());
  for (const auto& entry : fs::directory_iterator(prediction_dir))
    if (entry.is_regular_file() && entry.path().extension() == ".txt" && !gt_ids.count(entry.path().stem().string()))
      throw Error("prediction for frame " + entry.path().stem().string() + " has no GT file " + (gt_dir / entry.path().filename()).string(),
                  {entry.path().string(), entry.path().stem().string()});
  const std::vector<std::string> wanted = ids.empty() ? std::vector<std::string>(gt_ids.begin(), gt_ids.end()) : ids;
  std::vector<KittiEvalFrame> frames;
  for (const std::string& id : wanted) {
    if (!gt_ids.count(id)) throw Error("frame " + id + " has no GT file", {(gt_dir / (id + ".txt")).string(), id});
    KittiEvalFrame f;
    f.id = id;
    f.gt = data::read_kitti_label(gt_dir / (id + ".txt"));
    const fs::path prediction = prediction_dir / (id + ".txt");
    if (fs::exists(prediction, ec)) f.detections = data::read_kitti_label(prediction);
    for (std::size_t j = 0; j < f.detections.size(); ++j)
      if (!f.detections[j].score)
        throw Error("line " + std::to_string(j + 1) + ": a prediction needs a score (16 fields)", {prediction.string(), id});
    frames.push_back(std::move(f));
  }
  return frames;
}

std::string format_kitti_table(const std::vector<KittiApEntry>& entries) {
  std::string out;
  char line[256];
  for (std::size_t start = 0; start + 9 <= entries.size(); start += 9) {  // one class and overlap set: 3 metrics x 3 difficulties
    const KittiApEntry& first = entries[start];
    std::snprintf(line, sizeof line, "%s AP@%.2f, %.2f, %.2f (valid GT easy/moderate/hard: %lld/%lld/%lld):\n", first.cls.c_str(),
                  entries[start].min_overlap, entries[start + 3].min_overlap, entries[start + 6].min_overlap,
                  static_cast<long long>(entries[start].valid_gt), static_cast<long long>(entries[start + 1].valid_gt),
                  static_cast<long long>(entries[start + 2].valid_gt));
    out += line;
    for (int recall = 0; recall < 2; ++recall)
      for (int m = 0; m < 3; ++m) {
        const KittiApEntry* e = &entries[start + static_cast<std::size_t>(m) * 3];
        const auto ap = [&](int d) { return recall == 0 ? e[d].ap_r11 : e[d].ap_r40; };
        std::snprintf(line, sizeof line, "  %-5s AP %s: %.4f, %.4f, %.4f\n", to_string(e->metric), recall == 0 ? "R11" : "R40", ap(0), ap(1), ap(2));
        out += line;
      }
  }
  return out;
}

std::string kitti_entries_to_json(const std::vector<KittiApEntry>& entries, std::size_t frames) {
  nlohmann::ordered_json doc;
  doc["frames"] = frames;
  doc["entries"] = nlohmann::ordered_json::array();
  for (const KittiApEntry& e : entries)
    doc["entries"].push_back({{"class", e.cls},
                              {"metric", to_string(e.metric)},
                              {"difficulty", kitti_difficulty_name(e.difficulty)},
                              {"overlap_set", e.overlap_set == 0 ? "strict" : "loose"},
                              {"min_overlap", e.min_overlap},
                              {"ap_r40", e.ap_r40},
                              {"ap_r11", e.ap_r11},
                              {"valid_gt", e.valid_gt},
                              {"thresholds", e.thresholds},
                              {"precision", e.precision},
                              {"recall", e.recall}});
  return doc.dump(1) + "\n";
}

std::string evaluate_kitti_folders(const fs::path& gt, const fs::path& pred, const fs::path& frames_file, const KittiEvalParams& params,
                                   const fs::path& out) {
  std::error_code ec;
  const fs::path gt_dir = fs::is_directory(gt / "label_2", ec) ? gt / "label_2" : gt;
  const std::vector<std::string> ids = frames_file.empty() ? std::vector<std::string>{} : read_kitti_image_set(frames_file);
  const auto frames = read_kitti_eval_frames(gt_dir, pred, ids);
  const auto entries = evaluate_kitti(frames, params);
  write_file_atomic(out / "metrics.json", kitti_entries_to_json(entries, frames.size()));
  const std::string table = format_kitti_table(entries);
  write_file_atomic(out / "ap.txt", table);
  return table;
}

}  // namespace psa::trainer::det
