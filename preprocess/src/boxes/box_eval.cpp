#include "psa/preprocess/boxes/box_eval.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <unordered_map>

#include "psa/common/box_overlap.hpp"

namespace psa::preprocess {
namespace fs = std::filesystem;
namespace {

double wrapped_abs_deg(double a, double b, double period) {
  double d = std::fmod(a - b, period);
  if (d < 0) d += period;
  d = std::min(d, period - d);
  return d * 180.0 / std::numbers::pi;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

}  // namespace

double yaw_error_mod180_deg(double a, double b) { return wrapped_abs_deg(a, b, std::numbers::pi); }
double yaw_error_mod90_deg(double a, double b) { return wrapped_abs_deg(a, b, std::numbers::pi / 2); }

std::vector<GtMatch> match_gt_boxes(const PointCloud& cloud, std::span<const std::int32_t> labels,
                                    std::span<const cache::BoxRecord> boxes, std::span<const data::GtBox> gt,
                                    const BoxEvalParams& params) {
  check_per_point_size(labels.size(), cloud.size(), "labels");
  std::unordered_map<std::int32_t, const cache::BoxRecord*> by_cluster;
  for (const auto& b : boxes) by_cluster[b.cluster] = &b;
  std::vector<GtMatch> out;
  out.reserve(gt.size());
  for (std::size_t g = 0; g < gt.size(); ++g) {
    GtMatch m;
    m.gt_index = g;
    m.cls = gt[g].name.empty() ? "label_" + std::to_string(gt[g].label) : gt[g].name;
    const Box3D& box = gt[g].box;
    // A coarse circle test first: most points are far from any one box.
    const double reach2 = 0.25 * (box.l * box.l + box.w * box.w) + 1e-6;
    std::unordered_map<std::int32_t, std::uint64_t> votes;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const double dx = cloud.x[i] - box.cx, dy = cloud.y[i] - box.cy;
      if (!(dx * dx + dy * dy <= reach2) || !box.contains(cloud.x[i], cloud.y[i], cloud.z[i])) continue;
      ++m.gt_points;
      if (labels[i] >= 0) ++votes[labels[i]];
    }
    for (const auto& [cluster, count] : votes)
      if (count > m.matched_points || (count == m.matched_points && cluster < m.cluster)) {
        m.cluster = cluster;
        m.matched_points = count;
      }
    const auto it = by_cluster.find(m.cluster);
    if (m.cluster >= 0 && it != by_cluster.end()) {
      const cache::BoxRecord& rec = *it->second;
      m.counted = m.matched_points >= static_cast<std::uint64_t>(std::max(params.min_matched_points, 0));
      m.accepted = rec.accepted();
      m.bev_iou = bev_iou(rec.box, box);
      m.yaw_error_180_deg = yaw_error_mod180_deg(rec.box.yaw, box.yaw);
      m.yaw_error_90_deg = yaw_error_mod90_deg(rec.box.yaw, box.yaw);
    }
    out.push_back(std::move(m));
  }
  return out;
}

std::map<std::string, ClassSummary> summarize_matches(std::span<const GtMatch> matches) {
  struct Acc {
    ClassSummary s;
    std::vector<double> iou, y180, y90;
  };
  std::map<std::string, Acc> acc;
  for (const auto& m : matches) {
    if (!m.counted) continue;
    for (const std::string& key : {m.cls, std::string("all")}) {
      Acc& a = acc[key];
      ++a.s.objects;
      a.s.accepted += m.accepted ? 1 : 0;
      a.iou.push_back(m.bev_iou);
      a.y180.push_back(m.yaw_error_180_deg);
      a.y90.push_back(m.yaw_error_90_deg);
    }
  }
  std::map<std::string, ClassSummary> out;
  for (auto& [k, a] : acc) {
    a.s.median_iou = median(a.iou);
    a.s.median_yaw_180_deg = median(a.y180);
    a.s.median_yaw_90_deg = median(a.y90);
    out[k] = a.s;
  }
  return out;
}

std::vector<cache::BoxRecord> oracle_gt_records(const PointCloud& cloud, std::span<const std::int32_t> labels,
                                                std::span<const cache::BoxRecord> boxes, std::span<const data::GtBox> gt,
                                                const OracleParams& params) {
  BoxEvalParams match_params;
  match_params.min_matched_points = 1;
  const std::vector<GtMatch> matches = match_gt_boxes(cloud, labels, boxes, gt, match_params);
  std::unordered_map<std::int32_t, const GtMatch*> best;  // cluster -> GT match holding most of its points
  for (const GtMatch& m : matches) {
    if (m.cluster < 0 || m.matched_points == 0) continue;
    const GtMatch*& b = best[m.cluster];
    if (!b || m.matched_points > b->matched_points) b = &m;
  }
  std::vector<cache::BoxRecord> out(boxes.begin(), boxes.end());
  for (cache::BoxRecord& r : out) {
    const auto it = best.find(r.cluster);
    const bool enough = it != best.end() &&
                        static_cast<double>(it->second->matched_points) >= params.min_cluster_share * static_cast<double>(r.points);
    if (enough) {
      r.box = gt[it->second->gt_index].box;
      r.tag = cache::kAcceptedTag;
      r.reason.clear();
      r.method = "gt-oracle";
    } else {
      r.tag = "no_gt";
      r.reason = it == best.end() ? "oracle: no GT box holds a point of this cluster"
                                  : "oracle: the best GT box holds " + std::to_string(it->second->matched_points) + " of the cluster's " +
                                        std::to_string(r.points) + " points";
    }
  }
  return out;
}

}  // namespace psa::preprocess
