// Multi-frame box targets (temporal_aggregation.hpp) on hand-built sequences: a parked car seen from a sensor that
// drives past it (each scan sees only the faces turned to the sensor), a person walking beside it, flat ground.
// Checked: the car's clusters form one track and the person's none; the aggregated box is the same box in the
// world from every frame and closer to the car's true size than any single scan's; a neighbour merged into the car
// in one scan is voted out; ambiguous links are refused; the inputs are checked.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "psa/common/box_overlap.hpp"
#include "psa/common/error.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"
#include "psa/preprocess/boxes/temporal_aggregation.hpp"

namespace psa::preprocess {
namespace {

constexpr double kCarLength = 4.0, kCarWidth = 1.8, kCarHeight = 1.5;
const Eigen::Vector3d kCarCentre(9.0, 4.0, -0.95);  // world; its bottom on the ground at z = -1.7
constexpr double kCarYaw = 0.3;
constexpr double kVisibleDepth = 3.0;  // m beyond the nearest point a scan sees
constexpr int kFrames = 9;  // the sensor stays behind the car's rear face

Eigen::Isometry3d sensor_pose(int frame) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  // 10 m/s at 10 Hz with a slight turn and climb, towards the car and along its side.
  p.linear() = Eigen::AngleAxisd(0.01 * frame, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(1.0 * frame, 0.05 * frame, 0.005 * frame);
  return p;
}

struct Scan {
  PointCloud cloud;
  std::vector<std::int32_t> labels;
  void add(const Eigen::Isometry3d& pose, const Eigen::Vector3d& world, std::int32_t label) {
    const Eigen::Vector3d p = pose.inverse() * world;
    cloud.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), 0.5F);
    labels.push_back(label);
  }
};

// The car's side faces that the sensor at `eye` sees, sampled every 0.1 m (the roof is left out: a LiDAR at car
// height sees little of it), as cluster `label`. Like the thinning beams of a real scan, a scan keeps only the
// points within 2.5 m of the nearest one it sees, so no single scan has the whole length of the car. `stripe`
// >= 0 keeps only the 0.5 m stripes along the face whose parity is `stripe`.
void add_car(Scan& scan, const Eigen::Isometry3d& pose, std::int32_t label, int stripe = -1,
             const Eigen::Vector3d& car_centre = kCarCentre) {
  const Eigen::Vector3d eye = pose.translation();
  const Eigen::Matrix3d r = Eigen::AngleAxisd(kCarYaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double hl = kCarLength / 2, hw = kCarWidth / 2, hh = kCarHeight / 2;
  const Eigen::Vector3d normals[4] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}};
  std::vector<Eigen::Vector3d> seen;
  for (const Eigen::Vector3d& n : normals) {
    const Eigen::Vector3d centre = car_centre + r * Eigen::Vector3d(n.x() * hl, n.y() * hw, 0);
    if ((r * n).dot(eye - centre) <= 0) continue;  // turned away
    const Eigen::Vector3d along = n.x() != 0 ? Eigen::Vector3d(0, 1, 0) : Eigen::Vector3d(1, 0, 0);
    const double half = n.x() != 0 ? hw : hl;
    for (double s = -half; s <= half + 1e-9; s += 0.1) {
      if (stripe >= 0 && static_cast<int>(std::floor((s + half) / 0.5)) % 2 != stripe) continue;
      for (double z = -hh; z <= hh + 1e-9; z += 0.1)
        seen.push_back(car_centre + r * (Eigen::Vector3d(n.x() * hl, n.y() * hw, 0) + s * along) + Eigen::Vector3d(0, 0, z));
    }
  }
  double nearest = 1e9;
  for (const Eigen::Vector3d& p : seen) nearest = std::min(nearest, (p - eye).head<2>().norm());
  for (const Eigen::Vector3d& p : seen)
    if ((p - eye).head<2>().norm() < nearest + kVisibleDepth) scan.add(pose, p, label);
}

// A 0.6 x 0.6 x 1.7 m person walking 0.5 m per frame along x (5 m/s: far above the static drift limit).
void add_person(Scan& scan, const Eigen::Isometry3d& pose, int frame, std::int32_t label) {
  const Eigen::Vector3d centre(4.0 + 0.5 * frame, -4.0, -0.85);
  for (double a = 0; a < 2 * M_PI; a += 0.25)
    for (double z = -0.85; z <= 0.85; z += 0.1) scan.add(pose, centre + Eigen::Vector3d(0.3 * std::cos(a), 0.3 * std::sin(a), z), label);
}

void add_ground(Scan& scan, const Eigen::Isometry3d& pose) {
  for (double x = -10; x <= 40; x += 1.0)
    for (double y = -15; y <= 15; y += 1.0) scan.add(pose, Eigen::Vector3d(x, y, -1.7), cache::kGroundLabel);
}

Scan make_scan(int frame) {
  Scan s;
  const Eigen::Isometry3d pose = sensor_pose(frame);
  add_ground(s, pose);
  add_car(s, pose, 0);
  add_person(s, pose, frame, 1);
  return s;
}

std::vector<SequenceFrame> sequence_of(const std::vector<Scan>& scans) {
  std::vector<SequenceFrame> out;
  for (std::size_t f = 0; f < scans.size(); ++f) out.push_back({&scans[f].cloud, scans[f].labels, sensor_pose(static_cast<int>(f))});
  return out;
}

// The scans' hard visibility cut slides the part of the car they see along it at the sensor's speed, so its
// centroid drifts about 1 m per frame although the car stands still: these tests lift the drift cap and leave the
// moving-or-not decision to the shifted-overlap test alone (the walker's own drift, 0.5 m per frame, is far above
// the default cap as well).
AggregationParams window3() {
  AggregationParams p;
  p.window = 3;
  p.max_drift_per_frame = 1.5;
  return p;
}

FrameBoxesParams permissive_filters() {
  FrameBoxesParams p;
  p.filters = cluster_filter_preset("none");
  p.filter_preset = "none";
  return p;
}

TEST(TemporalAggregation, MoveBoxRoundTripsAndKeepsTheWorldBox) {
  const Box3D b{1.0, 2.0, -0.5, 4.0, 1.8, 1.5, 0.7};
  const Box3D there = move_box(b, sensor_pose(1), sensor_pose(4));
  const Box3D back = move_box(there, sensor_pose(4), sensor_pose(1));
  EXPECT_NEAR(back.cx, b.cx, 1e-12);
  EXPECT_NEAR(back.cy, b.cy, 1e-12);
  EXPECT_NEAR(back.cz, b.cz, 1e-12);
  EXPECT_NEAR(back.yaw, b.yaw, 1e-12);
  EXPECT_EQ(there.l, b.l);
  // In the world both are the same box.
  const Box3D w1 = move_box(b, sensor_pose(1), Eigen::Isometry3d::Identity()), w4 = move_box(there, sensor_pose(4), Eigen::Isometry3d::Identity());
  EXPECT_NEAR(w1.cx, w4.cx, 1e-12);
  EXPECT_NEAR(w1.yaw, w4.yaw, 1e-12);
}

TEST(TemporalAggregation, TheParkedCarFormsOneTrackAndTheWalkerNone) {
  std::vector<Scan> scans;
  for (int f = 0; f < kFrames; ++f) scans.push_back(make_scan(f));
  AggregationParams static_only = window3();
  static_only.moving = false;  // the walker would form a moving track (MovingObjectsAlignedByTheirCentroids)
  const auto tracks = link_object_tracks(sequence_of(scans), static_only);
  for (const auto& t : tracks) {
    std::printf("track:");
    for (const auto& m : t.members) std::printf(" %u/%d", m.frame, m.cluster);
    std::printf("\n");
  }
  ASSERT_EQ(tracks.size(), 1u);
  ASSERT_EQ(tracks[0].members.size(), static_cast<std::size_t>(kFrames));
  for (std::uint32_t f = 0; f < kFrames; ++f) EXPECT_EQ(tracks[0].members[f], (ClusterRef{f, 0}));
  // With the default drift cap the walker is refused as well.
  AggregationParams capped = static_only;
  capped.max_drift_per_frame = AggregationParams{}.max_drift_per_frame;
  for (const auto& t : link_object_tracks(sequence_of(scans), capped))
    for (const auto& m : t.members) EXPECT_EQ(m.cluster, 0);
  // Without aggregation, nothing is linked.
  EXPECT_TRUE(link_object_tracks(sequence_of(scans), AggregationParams{}).empty());
  // Frames more than `window` apart are not compared: with window 1 the track still forms through its neighbours.
  AggregationParams one = static_only;
  one.window = 1;
  EXPECT_EQ(link_object_tracks(sequence_of(scans), one).at(0).members.size(), static_cast<std::size_t>(kFrames));
}

TEST(TemporalAggregation, TheAggregatedBoxIsOneWorldBoxCloserToTheCar) {
  std::vector<Scan> scans;
  for (int f = 0; f < kFrames; ++f) scans.push_back(make_scan(f));
  FrameBoxer boxer(permissive_filters());
  const auto sequence = sequence_of(scans);
  const AggregatedBoxes result = aggregate_boxes(sequence, boxer, window3());
  ASSERT_EQ(result.frames.size(), static_cast<std::size_t>(kFrames));
  const Box3D truth{kCarCentre.x(), kCarCentre.y(), kCarCentre.z(), kCarLength, kCarWidth, kCarHeight, kCarYaw};
  std::vector<double> single_iou;
  std::vector<Box3D> world;
  for (std::size_t f = 0; f < kFrames; ++f) {
    const cache::BoxRecord& car = result.frames[f].records.at(0);
    EXPECT_EQ(car.aggregated_frames, static_cast<std::uint32_t>(kFrames));
    EXPECT_EQ(result.frames[f].records.at(1).aggregated_frames, static_cast<std::uint32_t>(kFrames));  // the walker's moving track
    world.push_back(move_box(car.box, sensor_pose(static_cast<int>(f)), Eigen::Isometry3d::Identity()));
    const FrameBoxes single = boxer.run(scans[f].cloud, scans[f].labels);
    single_iou.push_back(bev_iou(move_box(single.records.at(0).box, sensor_pose(static_cast<int>(f)), Eigen::Isometry3d::Identity()), truth));
  }
  for (std::size_t f = 1; f < kFrames; ++f) {
    EXPECT_NEAR(world[f].cx, world[0].cx, 1e-9);
    EXPECT_NEAR(world[f].cy, world[0].cy, 1e-9);
    EXPECT_NEAR(world[f].cz, world[0].cz, 1e-9);
    EXPECT_NEAR(std::remainder(world[f].yaw - world[0].yaw, M_PI), 0.0, 1e-9);
    EXPECT_EQ(world[f].l, world[0].l);
  }
  const double aggregated = bev_iou(world[0], truth);
  std::printf("aggregated world box: centre (%.3f, %.3f, %.3f) lwh (%.3f, %.3f, %.3f) yaw %.3f, %llu points\n", world[0].cx, world[0].cy, world[0].cz,
              world[0].l, world[0].w, world[0].h, world[0].yaw, static_cast<unsigned long long>(result.frames[0].records[0].points));
  std::sort(single_iou.begin(), single_iou.end());
  const double median_single = single_iou[single_iou.size() / 2];
  std::printf("BEV IoU with the true car: aggregated %.3f; single scans median %.3f, worst %.3f, best %.3f\n", aggregated, median_single,
              single_iou.front(), single_iou.back());
  EXPECT_GT(aggregated, 0.9);
  EXPECT_GT(aggregated, median_single + 0.1);
  EXPECT_EQ(result.stats.tracks.size(), 2u);  // the car's and the walker's
  EXPECT_EQ(result.stats.written, 2u);
}

// aggregate.moving: the walker's scans form a moving track, aligned by their centroids; its box follows the walker
// (at each scan's own position) and keeps the walker's size, while the parked car stays a static track.
TEST(TemporalAggregation, MovingObjectsAlignedByTheirCentroids) {
  std::vector<Scan> scans;
  for (int f = 0; f < kFrames; ++f) scans.push_back(make_scan(f));
  AggregationParams p = window3();
  p.moving = true;
  const auto tracks = link_object_tracks(sequence_of(scans), p);
  ASSERT_EQ(tracks.size(), 2u);
  EXPECT_FALSE(tracks[0].moving);
  EXPECT_TRUE(tracks[1].moving);
  EXPECT_EQ(tracks[1].members.size(), static_cast<std::size_t>(kFrames));
  FrameBoxer boxer(permissive_filters());
  const auto sequence = sequence_of(scans);
  const AggregatedBoxes result = aggregate_boxes(sequence, boxer, p);
  for (int f = 0; f < kFrames; ++f) {
    const cache::BoxRecord& walker = result.frames[static_cast<std::size_t>(f)].records.at(1);
    EXPECT_EQ(walker.aggregated_frames, static_cast<std::uint32_t>(kFrames));
    const Box3D w = move_box(walker.box, sensor_pose(f), Eigen::Isometry3d::Identity());
    EXPECT_NEAR(w.cx, 4.0 + 0.5 * f, 0.05) << f;  // where the walker is in this scan
    EXPECT_NEAR(w.cy, -4.0, 0.05);
    EXPECT_LT(std::max(w.l, w.w), 0.7);  // not smeared along its path
  }
}

// A car driving 0.5 m per frame along its heading, overtaken by the sensor (1 m per frame): the first scans see its
// rear and the start of its side, later ones more of the side, so the centroid of what a scan sees moves otherwise
// than the car does (the scans that see only the side stay apart: their clusters overlap too little). Aligned by
// the centroid difference the tracked scans smear into a longer box that drifts against the car; refined by ICP
// they are one rigid object, whose box keeps one offset to the car (the part no tracked scan saw) in every scan.
TEST(TemporalAggregation, AMovingCarIsAlignedByIcpWhereCentroidsMislead) {
  const Eigen::Vector3d heading(std::cos(kCarYaw), std::sin(kCarYaw), 0);
  const auto centre_at = [&](int f) { return Eigen::Vector3d(kCarCentre + heading * (0.5 * f - 5.0)); };
  std::vector<Scan> scans;
  for (int f = 0; f < kFrames; ++f) {
    Scan s;
    add_ground(s, sensor_pose(f));
    add_car(s, sensor_pose(f), 0, -1, centre_at(f));
    scans.push_back(std::move(s));
  }
  const auto sequence = sequence_of(scans);
  FrameBoxer boxer(permissive_filters());
  AggregationParams p = window3();
  p.max_drift_per_frame = 0.05;  // the car's 0.5 m per frame is motion, not a changing view
  const auto tracks = link_object_tracks(sequence, p);
  ASSERT_EQ(tracks.size(), 1u);
  ASSERT_TRUE(tracks[0].moving);
  ASSERT_GE(tracks[0].members.size(), 5u);
  struct Fit {
    double error_spread = 0;  // max - min over the tracked scans of the box centre's distance to the car's
    double length = 0;
  };
  const auto fit = [&](const std::string& alignment) {
    p.moving_alignment = alignment;
    const AggregatedBoxes result = aggregate_boxes(sequence, boxer, p);
    double lo = 1e9, hi = 0;
    Fit out;
    for (const ClusterRef& m : tracks[0].members) {
      const cache::BoxRecord& car = result.frames[m.frame].records.at(0);
      EXPECT_EQ(car.aggregated_frames, tracks[0].members.size());
      const Box3D w = move_box(car.box, sensor_pose(static_cast<int>(m.frame)), Eigen::Isometry3d::Identity());
      const Eigen::Vector3d truth = centre_at(static_cast<int>(m.frame));
      const double error = std::hypot(w.cx - truth.x(), w.cy - truth.y());
      lo = std::min(lo, error), hi = std::max(hi, error);
      out.length = std::max(w.l, w.w);
    }
    out.error_spread = hi - lo;
    return out;
  };
  const Fit icp = fit("icp"), by_centroid = fit("centroid");
  EXPECT_LT(icp.error_spread, 0.02);          // one rigid box that moves with the car
  EXPECT_GT(by_centroid.error_spread, 0.2);  // a box that drifts against it
  EXPECT_LE(icp.length, kCarLength + 0.05);   // never longer than the car
  EXPECT_GT(by_centroid.length, icp.length + 0.1);  // the smear
}

// aggregate.max_turn_deg: a union whose box turns against the reference scan's own box is refused and the members
// keep their own boxes. Scan 4's car cluster also holds a dense 3 m line leaving the car at 45 degrees (a fence the
// clusterer merged once): that scan becomes the reference, its own box turns with the line, the union (which votes
// the line out) does not.
TEST(TemporalAggregation, AUnionTurnedAgainstTheReferenceBoxIsRefused) {
  std::vector<Scan> scans;
  for (int f = 0; f < kFrames; ++f) scans.push_back(make_scan(f));
  const Eigen::Vector3d corner = kCarCentre + Eigen::AngleAxisd(kCarYaw, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d(-2.0, -0.9, 0);
  const Eigen::Vector3d out(std::cos(kCarYaw + M_PI * 0.75), std::sin(kCarYaw + M_PI * 0.75), 0);
  for (double s = 0.05; s <= 3.0; s += 0.02)
    for (double z = -0.7; z <= 0.7; z += 0.1) scans[4].add(sensor_pose(4), corner + s * out + Eigen::Vector3d(0, 0, z), 0);
  const auto sequence = sequence_of(scans);
  FrameBoxer boxer(permissive_filters());
  AggregationParams p = window3();
  p.moving = false;
  p.max_turn_deg = 0;  // off
  const AggregatedBoxes written = aggregate_boxes(sequence, boxer, p);
  ASSERT_EQ(written.stats.written, 1u);
  std::size_t most = 0, reference = 0;  // the reference: the scan where the car has most points
  for (std::size_t f = 0; f < scans.size(); ++f) {
    const auto n = static_cast<std::size_t>(std::count(scans[f].labels.begin(), scans[f].labels.end(), 0));
    if (n > most) most = n, reference = f;
  }
  ASSERT_EQ(reference, 4u);
  const Box3D own = boxer.run(scans[4].cloud, scans[4].labels).records.at(0).box;
  const double turn = yaw_error_mod90_deg(written.frames[4].records.at(0).box.yaw, own.yaw);
  ASSERT_GT(turn, 2.0);
  p.max_turn_deg = turn / 2;
  const AggregatedBoxes refused = aggregate_boxes(sequence, boxer, p);
  EXPECT_EQ(refused.stats.written, 0u);
  EXPECT_EQ(refused.stats.refused, 1u);
  for (std::size_t f = 0; f < scans.size(); ++f) {
    const cache::BoxRecord& car = refused.frames[f].records.at(0);
    EXPECT_EQ(car.aggregated_frames, 0u);
    EXPECT_EQ(car.box.yaw, boxer.run(scans[f].cloud, scans[f].labels).records.at(0).box.yaw);
  }
}

TEST(TemporalAggregation, ANeighbourMergedInOneScanIsVotedOut) {
  std::vector<Scan> scans;
  for (int f = 0; f < kFrames; ++f) scans.push_back(make_scan(f));
  // Scan 2's car cluster also holds a 1 m post 1.5 m beside the car (a bush the clusterer merged once).
  for (double z = -1.6; z <= -0.6; z += 0.05) scans[2].add(sensor_pose(2), kCarCentre + Eigen::Vector3d(-0.6, 2.3, z - kCarCentre.z() - 0.9), 0);
  FrameBoxer boxer(permissive_filters());
  const auto sequence = sequence_of(scans);
  AggregationParams p = window3();
  const Box3D voted = aggregate_boxes(sequence, boxer, p).frames[0].records.at(0).box;
  p.min_support = 1;
  const Box3D all = aggregate_boxes(sequence, boxer, p).frames[0].records.at(0).box;
  EXPECT_LT(voted.w, kCarWidth + 0.15);
  EXPECT_GT(voted.w * voted.l + 1.0, kCarWidth * kCarLength);
  EXPECT_GT(all.w * all.l, voted.w * voted.l + 1.0);  // the post widens the box when every point counts
}

// A union that the filters reject while the members' own boxes pass is not written: with a 9.5 m^3 volume cap the
// whole car (10.8 m^3) is too big, its partial views are not.
TEST(TemporalAggregation, AUnionTheFiltersRejectLeavesTheMembersTheirOwnBoxes) {
  std::vector<Scan> scans;
  for (int f = 0; f < kFrames; ++f) scans.push_back(make_scan(f));
  FrameBoxesParams capped = permissive_filters();
  capped.filters.max_box_volume = 9.5;
  FrameBoxer boxer(capped);
  const auto sequence = sequence_of(scans);
  const AggregatedBoxes result = aggregate_boxes(sequence, boxer, window3());
  EXPECT_EQ(result.stats.tracks.size(), 2u);
  EXPECT_EQ(result.stats.refused, 1u);  // the car
  EXPECT_EQ(result.stats.written, 1u);  // the walker (0.5 m^3)
  for (std::size_t f = 0; f < kFrames; ++f) {
    const FrameBoxes single = boxer.run(scans[f].cloud, scans[f].labels);
    EXPECT_EQ(result.frames[f].records.at(0).aggregated_frames, 0u);
    EXPECT_EQ(result.frames[f].records.at(0).box.l, single.records.at(0).box.l);
    EXPECT_EQ(result.frames[f].records.at(0).tag, single.records.at(0).tag);
  }
  EXPECT_TRUE(boxer.run(scans[0].cloud, scans[0].labels).records.at(0).accepted());
}

TEST(TemporalAggregation, AmbiguousLinksAreRefused) {
  // Scan 1 holds the car as two clusters of alternate 0.5 m stripes: each overlaps scan 0's car about equally, so
  // neither link is unambiguous. With one of them alone the link is made.
  std::vector<Scan> scans(2);
  for (int f = 0; f < 2; ++f) add_ground(scans[static_cast<std::size_t>(f)], sensor_pose(f));
  add_car(scans[0], sensor_pose(0), 0);
  add_car(scans[1], sensor_pose(1), 0, 0);
  Scan alone = scans[1];
  add_car(scans[1], sensor_pose(1), 1, 1);
  AggregationParams p = window3();
  p.max_drift_per_frame = 1.0;  // the stripes' centroids sit off the whole car's
  EXPECT_TRUE(link_object_tracks(sequence_of(scans), p).empty());
  scans[1] = alone;
  const auto tracks = link_object_tracks(sequence_of(scans), p);
  ASSERT_EQ(tracks.size(), 1u);
  EXPECT_EQ(tracks[0].members[1], (ClusterRef{1, 0}));
}

TEST(TemporalAggregation, InputsAndParametersAreChecked) {
  std::vector<Scan> scans{make_scan(0), make_scan(1)};
  auto sequence = sequence_of(scans);
  sequence[1].labels = sequence[1].labels.subspan(1);
  try {
    link_object_tracks(sequence, window3());
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("aggregation frame 1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cloud has"), std::string::npos) << e.what();
  }
  sequence = sequence_of(scans);
  sequence[0].pose.translation().x() = NAN;
  EXPECT_THROW(link_object_tracks(sequence, window3()), Error);
  EXPECT_TRUE(link_object_tracks(std::span<const SequenceFrame>(), window3()).empty());
  for (const auto& bad : std::vector<void (*)(AggregationParams&)>{
           [](AggregationParams& p) { p.window = -1; }, [](AggregationParams& p) { p.min_overlap = 0; },
           [](AggregationParams& p) { p.min_support = 0; }, [](AggregationParams& p) { p.link_voxel = 0; },
           [](AggregationParams& p) { p.max_runner_up = 1.5; }, [](AggregationParams& p) { p.chunk_frames = 1; }}) {
    AggregationParams p = window3();
    bad(p);
    EXPECT_THROW(p.validate(), UsageError);
  }
  EXPECT_EQ(AggregationParams{}.canonical_text(), "");  // off: the cache parameter hash stays as before
  EXPECT_NE(window3().canonical_text().find("window: 3"), std::string::npos);
}

}  // namespace
}  // namespace psa::preprocess
