#pragma once
// Box targets from several frames (psa-fitboxes --aggregate K, docs/boxes.md). A single scan sees one side of an
// object, so its fitted box is too small and off-centre. Here the clusters of a sequence's frames are moved into
// the world with the frames' LiDAR poses, clusters of frames at most K apart that occupy the same world voxels are
// linked (a moving object's clusters once the later one is shifted back by their centroid drift), linked clusters
// form object tracks (at most one cluster per frame; static and moving tracks apart), and each track's box is fitted
// once on the union of its clusters' points (a moving track's aligned by their centroids, refined by bird's-eye ICP
// for large objects: bev_alignment.hpp) in the frame where the
// object has most points, then written to every frame of the track in that frame's coordinates.
// Clusters without a track keep their single-frame box.
#include <Eigen/Geometry>

#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "psa/common/config.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"

namespace psa::preprocess {

struct AggregationParams {
  int window = 0;                    // K: clusters of frames up to K apart are compared; 0 = no aggregation
  double link_voxel = 0.25;          // m: world voxel of the overlap test (about the beam spacing at 15 m)
  double min_overlap = 0.3;          // shared voxels / voxels of the larger cluster needed to link two clusters
  double max_runner_up = 0.5;        // a link needs every rival's overlap below this share of its own, both ways
  double max_drift_per_frame = 0.05;  // m: the centroids of linked clusters may move this much per frame apart, or
  double max_drift_share = 0.03;      // this share of the larger one's bird's-eye diagonal if more: the changing
                                      // view moves a parked car's centroid more than a pole's, while a walker
                                      // (0.14 m per 10 Hz frame) must stay out. Within the allowance, a pair is
                                      // taken for a moving object (and not linked) when the later cluster overlaps
                                      // better shifted back by the drift. Both values gave the best medians on
                                      // psa-synth (docs/boxes.md)
  bool moving = true;                // also aggregate moving objects: links whose later cluster overlaps better
                                     // shifted back by the centroid drift form moving tracks, whose clusters are
                                     // aligned (moving_alignment) before the union (cyclists 0.60 -> 0.69 median
                                     // BEV IoU on psa-synth v64, docs/boxes.md)
  double max_moving_drift_per_frame = 2.0;  // m: a moving object's centroid moves at most this much per frame (20 m/s)
  std::string moving_alignment = "icp";  // how a moving track's scans are put on top of each other before the union:
                                         // "centroid" (their centroid difference) or "icp" (that difference refined
                                         // in the bird's-eye view by translation-only ICP against the reference
                                         // scan: a passing object shows other faces in every scan, which moves
                                         // its centroid by up to half its length)
  double icp_min_diagonal = 3.0;         // m: ICP only for objects whose reference scan spans at least this bird's-
                                         // eye diagonal (cars, trucks, buses); smaller ones keep the centroid
                                         // difference, which is nearly unbiased for them while their few faces
                                         // give ICP little to register (psa-synth v32 persons 0.68 -> 0.62 with
                                         // ICP, cars 0.80 -> 0.87; docs/boxes.md)
  double max_turn_deg = 20;          // deg: a union box turned by more than this (mod 90) against the reference
                                     // scan's own accepted box (if elongated: its long side >= 1.5x the short
                                     // one) is refused, the members keep their own boxes; a
                                     // misaligned or misassociated union turns, a partial view rarely does
                                     // (psa-synth v32 cars 0.581 -> 0.615 on one set, cyclists 0.324 -> 0.375
                                     // on another, no class lower than without it; docs/boxes.md). 0 = no such check
  int min_support = 2;               // a union point is kept when its link_voxel holds points of at least this many
                                     // of the track's frames: a neighbour merged into the cluster in one frame would
                                     // otherwise widen the box, which encloses every point
  double union_voxel = 0.05;         // m: the union keeps the lowest and highest point of each bird's-eye cell of
                                     // this size: the z extent stays exact and long tracks cost a bounded fit
  int chunk_frames = 100;            // frames of a sequence processed together; tracks do not cross chunk borders,
                                     // which bounds the memory to chunk_frames scans per worker

  void validate() const;           // psa::UsageError naming the value
  std::string canonical_text() const;  // every value, for the cache parameter hash ("" when window is 0)
  bool enabled() const { return window > 0; }
};

// Binds "aggregate.*".
config::Params bind_params(AggregationParams& p);

// One scan of a sequence: its points, its cluster cache's labels, its LiDAR pose (x_world = pose * x_scan).
struct SequenceFrame {
  const PointCloud* cloud = nullptr;
  std::span<const std::int32_t> labels;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

// What aggregation keeps of a scan once its single-scan boxes are fitted: the clustered points alone (finite, label
// >= 0) grouped by cluster, in the scan's own coordinates, so a block of scans costs a fraction of their clouds.
struct ScanClusters {
  PointCloud points;                    // cluster c is points [offsets[c], offsets[c + 1])
  std::vector<std::uint32_t> offsets;   // clusters + 1 entries
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  FrameBoxes boxes;                     // the scan's single-scan records (FrameBoxer::run), replaced by aggregation

  std::size_t clusters() const { return offsets.empty() ? 0 : offsets.size() - 1; }
};

// Groups a scan's clustered points. psa::Error when labels and cloud differ in size, a label is below -2 or the
// pose is not finite.
ScanClusters gather_clusters(const PointCloud& cloud, std::span<const std::int32_t> labels, const Eigen::Isometry3d& pose);

struct ClusterRef {
  std::uint32_t frame = 0;   // index into the frames given
  std::int32_t cluster = 0;  // cluster id in that frame
  bool operator==(const ClusterRef&) const = default;
};

// Clusters of one object in several frames, by frame; at least two, at most one per frame.
struct ObjectTrack {
  std::vector<ClusterRef> members;
  bool moving = false;                     // linked as a moving object: members are aligned (moving_alignment)
  std::vector<Eigen::Vector3d> centroids;  // world centroid of each member's points
};

// Links the clusters of `frames` (in time order) into tracks; deterministic.
std::vector<ObjectTrack> link_object_tracks(std::span<const ScanClusters> frames, const AggregationParams& params);
// The same from whole scans; psa::Error naming the frame index for bad input.
std::vector<ObjectTrack> link_object_tracks(std::span<const SequenceFrame> frames, const AggregationParams& params);

struct AggregationStats {
  std::vector<ObjectTrack> tracks;  // every track found
  std::size_t written = 0;          // tracks whose union box replaced the members' boxes
  std::size_t refused = 0;          // tracks whose union the filters rejected while a member's own box passed
  double ms_link = 0;               // linking the clusters
  double ms_union = 0;              // building the unions and fitting their boxes
};

// Replaces the records of tracked clusters in `frames[i].boxes`: for each track, the union of its clusters (moved
// into the frame of its largest member, the reference; voted on by min_support; thinned per union_voxel column) is measured, fitted and filtered by `boxer` like any cluster, with the ground height found under
// the reference's own cluster, and the resulting record (box, tag, reason) is moved into every member's frame.
// Aggregated records carry aggregated_frames = the track's size and points = the union's. A union rejected by the
// filters while some member's own box was accepted is not written: the members keep their own boxes.
AggregationStats aggregate_boxes(std::span<ScanClusters> frames, FrameBoxer& boxer, const AggregationParams& params);

// Whole scans: FrameBoxer::run on each, then the above. Returns every frame's records.
struct AggregatedBoxes {
  std::vector<FrameBoxes> frames;  // one per frame: records in cluster id order
  AggregationStats stats;
};
AggregatedBoxes aggregate_boxes(std::span<const SequenceFrame> frames, FrameBoxer& boxer, const AggregationParams& params);

// An upright box of frame `from` expressed in frame `to`: centre through to^-1 * from, yaw turned by the relative
// rotation's heading about z (exact for level poses; for tilted ones the box stays upright).
Box3D move_box(const Box3D& box, const Eigen::Isometry3d& from, const Eigen::Isometry3d& to);

}  // namespace psa::preprocess
