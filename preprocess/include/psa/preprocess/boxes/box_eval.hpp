#pragma once
// Scoring fitted boxes against ground-truth boxes (synthetic frames from psa-synth, the real KITTI and
// nuScenes frames with .boxes.json). Each GT box is matched to the cluster holding most of the frame's
// points inside it; the comparison is that cluster's fitted box against the GT box: bird's-eye IoU and the
// heading error modulo 180 degrees (a box has no front) and modulo 90 degrees (nor a long side, for
// near-square footprints and for fits that swap length and width).
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/frame.hpp"

namespace psa::preprocess {

struct BoxEvalParams {
  int min_matched_points = 50;  // a GT object counts when its cluster has at least this many points in it
};

struct GtMatch {
  std::size_t gt_index = 0;          // index into the GT list
  std::string cls;                   // GT class name, or "label_<id>" when the file has none
  std::uint64_t gt_points = 0;       // frame points inside the GT box
  std::int32_t cluster = -1;         // matched cluster id (-1: no cluster point inside the box)
  std::uint64_t matched_points = 0;  // of the GT box's points, those in the matched cluster
  bool counted = false;              // matched_points >= min_matched_points: enters the statistics
  bool accepted = false;             // the matched cluster's box passed the filters
  double bev_iou = 0;                // fitted box vs GT footprint
  double yaw_error_180_deg = 0;      // |heading difference| wrapped to [0, 90]
  double yaw_error_90_deg = 0;       // |heading difference| wrapped to [0, 45]
};

// Heading differences in degrees, wrapped as in GtMatch.
double yaw_error_mod180_deg(double a, double b);
double yaw_error_mod90_deg(double a, double b);

// Matches every GT box (see above). `labels` are the cluster cache's; `boxes` the box cache's records
// (looked up by cluster id). Throws psa::Error when labels and cloud differ in size.
std::vector<GtMatch> match_gt_boxes(const PointCloud& cloud, std::span<const std::int32_t> labels,
                                    std::span<const cache::BoxRecord> boxes, std::span<const data::GtBox> gt,
                                    const BoxEvalParams& params = {});

struct ClassSummary {
  std::size_t objects = 0;          // counted GT objects
  std::size_t accepted = 0;         // of those, matched to an accepted box
  double median_iou = 0;            // median BEV IoU
  double median_yaw_180_deg = 0;    // median heading error mod 180 degrees
  double median_yaw_90_deg = 0;     // median heading error mod 90 degrees
};

// Per class over the counted matches, plus the key "all".
std::map<std::string, ClassSummary> summarize_matches(std::span<const GtMatch> matches);

struct OracleParams {
  double min_cluster_share = 0.5;  // a GT box is given to a cluster only if its points are >= this share of the cluster's
};

// The oracle box targets, for separating "the box pretext does not help" from "our fitted boxes are bad": every
// record of `boxes` keeps its cluster, and the cluster that a GT box is matched to (match_gt_boxes, any number of
// points) takes that GT box, accepted, method "gt-oracle", when the GT box holds at least min_cluster_share of
// the cluster's points (of several GT boxes, the one holding most). Every other record is rejected with tag
// "no_gt". Throws psa::Error when labels and cloud differ in size.
std::vector<cache::BoxRecord> oracle_gt_records(const PointCloud& cloud, std::span<const std::int32_t> labels,
                                                std::span<const cache::BoxRecord> boxes, std::span<const data::GtBox> gt,
                                                const OracleParams& params = {});


}  // namespace psa::preprocess
