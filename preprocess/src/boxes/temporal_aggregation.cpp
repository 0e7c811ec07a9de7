#include "psa/preprocess/boxes/temporal_aggregation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/error.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/preprocess/boxes/bev_alignment.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"

namespace psa::preprocess {

void AggregationParams::validate() const {
  const auto positive = [](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) throw UsageError(std::string("aggregate.") + name + " must be > 0, got " + std::to_string(v));
  };
  if (window < 0) throw UsageError("aggregate.window must be >= 0 frames, got " + std::to_string(window));
  positive(link_voxel, "link_voxel");
  positive(union_voxel, "union_voxel");
  positive(max_drift_per_frame, "max_drift_per_frame");
  positive(max_moving_drift_per_frame, "max_moving_drift");
  if (!(max_drift_share >= 0) || !std::isfinite(max_drift_share)) throw UsageError("aggregate.max_drift_share must be >= 0, got " + std::to_string(max_drift_share));
  if (!(min_overlap > 0 && min_overlap <= 1)) throw UsageError("aggregate.min_overlap must lie in (0, 1], got " + std::to_string(min_overlap));
  if (!(max_runner_up > 0 && max_runner_up <= 1)) throw UsageError("aggregate.max_runner_up must lie in (0, 1], got " + std::to_string(max_runner_up));
  if (!(max_turn_deg >= 0 && max_turn_deg <= 45)) throw UsageError("aggregate.max_turn_deg must lie in [0, 45], got " + std::to_string(max_turn_deg));
  if (min_support < 1) throw UsageError("aggregate.min_support must be >= 1 frame, got " + std::to_string(min_support));
  if (chunk_frames < 2) throw UsageError("aggregate.chunk_frames must be >= 2, got " + std::to_string(chunk_frames));
  if (!(icp_min_diagonal >= 0) || !std::isfinite(icp_min_diagonal))
    throw UsageError("aggregate.icp_min_diagonal must be >= 0 m, got " + std::to_string(icp_min_diagonal));
  if (moving_alignment != "centroid" && moving_alignment != "icp")
    throw UsageError("aggregate.moving_alignment must be centroid or icp, got '" + moving_alignment + "'");
}

config::Params bind_params(AggregationParams& p) {
  config::Params c;
  c.add("window", &p.window, "frames apart whose clusters are compared (--aggregate K; 0 = off)");
  struct Length {
    const char* key;
    double* value;
    const char* help;
  };
  for (const Length& k : {Length{"link_voxel", &p.link_voxel, "world voxel of the overlap test, m (0.25)"},
                          Length{"min_overlap", &p.min_overlap, "shared voxels over the larger cluster's voxels needed for a link (0.3)"},
                          Length{"max_runner_up", &p.max_runner_up, "rivals' overlap must stay below this share of the link's own (0.5)"},
                          Length{"max_drift_per_frame", &p.max_drift_per_frame, "centroid motion per frame always allowed between linked clusters, m (0.05)"},
                          Length{"max_drift_share", &p.max_drift_share, "or this share of the larger cluster's bird's-eye diagonal per frame (0.03)"},
                          Length{"union_voxel", &p.union_voxel, "the union keeps the lowest and highest point per bird's-eye cell of this size, m (0.05)"}})
    c.add(k.key, k.value, k.help);
  c.add("moving", &p.moving, "also aggregate moving objects, aligned by moving_alignment (true)");
  c.add("max_moving_drift", &p.max_moving_drift_per_frame, "a moving object's centroid moves at most this much per frame, m (2)");
  c.add("moving_alignment", &p.moving_alignment, "a moving track's scans aligned by their centroids (centroid) or refined by ICP (icp)");
  c.add("icp_min_diagonal", &p.icp_min_diagonal, "ICP only for objects of at least this bird's-eye diagonal, m (3)");
  c.add("max_turn_deg", &p.max_turn_deg, "refuse a union box turned by more than this against the reference's own box, deg (20; 0 = off)");
  c.add("min_support", &p.min_support, "frames of the track a union point's voxel must have points of (2)");
  c.add("chunk_frames", &p.chunk_frames, "frames of a sequence processed together; tracks stay within a chunk (100)");
  return c;
}

std::string AggregationParams::canonical_text() const {
  if (!enabled()) return {};
  AggregationParams copy = *this;
  return "# aggregate.\n" + bind_params(copy).to_yaml();
}

Box3D move_box(const Box3D& box, const Eigen::Isometry3d& from, const Eigen::Isometry3d& to) {
  const Eigen::Isometry3d relative = to.inverse() * from;
  const Eigen::Vector3d centre = relative * Eigen::Vector3d(box.cx, box.cy, box.cz);
  const Eigen::Vector3d heading = relative.linear() * Eigen::Vector3d(std::cos(box.yaw), std::sin(box.yaw), 0.0);
  Box3D out = box;
  out.cx = centre.x(), out.cy = centre.y(), out.cz = centre.z();
  out.yaw = std::atan2(heading.y(), heading.x());
  return out;
}

namespace {

// 21 bits per axis around zero: +-1M voxels, 262 km at 0.25 m and 52 km at 0.05 m.
std::uint64_t pack_voxel(std::int64_t ix, std::int64_t iy, std::int64_t iz) {
  const auto axis = [](std::int64_t i) { return static_cast<std::uint64_t>(i + (1 << 20)) & 0x1FFFFF; };
  return axis(ix) | (axis(iy) << 21) | (axis(iz) << 42);
}

// What the linker knows of one cluster: its world voxels (sorted, unique) and world centroid.
struct ClusterFootprint {
  std::vector<std::uint64_t> voxels;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double diagonal = 0;  // m: of its world bird's-eye bounding box
};

struct FrameFootprints {
  std::vector<ClusterFootprint> clusters;
  std::unordered_map<std::uint64_t, std::int32_t> owner;  // voxel -> its cluster; kShared where several meet
};
constexpr std::int32_t kShared = -1;

Eigen::Vector3d point_of(const PointCloud& c, std::size_t i) { return Eigen::Vector3d(c.x[i], c.y[i], c.z[i]); }

FrameFootprints footprints_of(const ScanClusters& f, double voxel) {
  FrameFootprints out;
  out.clusters.resize(f.clusters());
  out.owner.reserve(f.points.size() / 4);
  std::vector<Eigen::Vector3d> world;
  std::vector<bool> seen;
  for (std::size_t c = 0; c < f.clusters(); ++c) {
    ClusterFootprint& fp = out.clusters[c];
    const std::uint32_t begin = f.offsets[c], end = f.offsets[c + 1];
    if (end == begin) continue;
    world.clear();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max()), hi = -lo;
    for (std::uint32_t i = begin; i < end; ++i) {
      world.push_back(f.pose * point_of(f.points, i));
      fp.centroid += world.back();
      lo = lo.cwiseMin(world.back());
      hi = hi.cwiseMax(world.back());
    }
    fp.centroid /= static_cast<double>(end - begin);
    fp.diagonal = (hi - lo).head<2>().norm();
    // Distinct voxels through a bitmap over the cluster's own voxel box (a cluster spans a few metres), in
    // increasing key order afterwards so the footprint does not depend on the point order.
    const double inv = 1.0 / voxel;
    const auto cell = [&](double v) { return static_cast<std::int64_t>(std::floor(v * inv)); };
    const std::int64_t x0 = cell(lo.x()), y0 = cell(lo.y()), z0 = cell(lo.z());
    const std::int64_t nx = cell(hi.x()) - x0 + 1, ny = cell(hi.y()) - y0 + 1, nz = cell(hi.z()) - z0 + 1;
    seen.assign(static_cast<std::size_t>(nx * ny * nz), false);
    for (const Eigen::Vector3d& w : world) {
      const std::int64_t ix = cell(w.x()), iy = cell(w.y()), iz = cell(w.z());
      const std::size_t k = static_cast<std::size_t>(((ix - x0) * ny + (iy - y0)) * nz + (iz - z0));
      if (seen[k]) continue;
      seen[k] = true;
      fp.voxels.push_back(pack_voxel(ix, iy, iz));
    }
    std::sort(fp.voxels.begin(), fp.voxels.end());
    for (const std::uint64_t v : fp.voxels) {
      const auto [it, inserted] = out.owner.emplace(v, static_cast<std::int32_t>(c));
      if (!inserted && it->second != static_cast<std::int32_t>(c)) it->second = kShared;
    }
  }
  return out;
}

struct Link {
  ClusterRef a, b;  // a in the earlier frame
  double overlap = 0;  // for a moving link: the overlap once b is shifted back by the drift
  bool moving = false;
};

// Overlap of every cluster of frame `fa` with the clusters of `fb` it shares voxels with: shared / the larger one's
// voxels. Over the smaller one's, a small cluster inside a larger one (a pole that another frame merged with the
// tree beside it) would link with full overlap and the union would take in the tree.
std::vector<Link> overlaps(const FrameFootprints& A, const FrameFootprints& B, std::uint32_t fa, std::uint32_t fb) {
  std::vector<Link> out;
  std::unordered_map<std::int32_t, std::size_t> shared;
  for (std::size_t a = 0; a < A.clusters.size(); ++a) {
    shared.clear();
    for (const std::uint64_t v : A.clusters[a].voxels) {
      const auto it = B.owner.find(v);
      if (it != B.owner.end() && it->second != kShared) ++shared[it->second];
    }
    for (const auto& [b, count] : shared) {
      const std::size_t larger = std::max(A.clusters[a].voxels.size(), B.clusters[static_cast<std::size_t>(b)].voxels.size());
      out.push_back({{fa, static_cast<std::int32_t>(a)}, {fb, b}, static_cast<double>(count) / static_cast<double>(larger)});
    }
  }
  return out;
}

// Voxels of `a` that land on voxels of cluster `b` of frame B when moved by `shift` (m, rounded to whole voxels).
double shifted_overlap(const ClusterFootprint& a, const FrameFootprints& B, std::int32_t b, const Eigen::Vector3d& shift, double voxel) {
  const auto steps = [&](double v) { return static_cast<std::int64_t>(std::llround(v / voxel)); };
  const std::int64_t sx = steps(shift.x()), sy = steps(shift.y()), sz = steps(shift.z());
  if (sx == 0 && sy == 0 && sz == 0) return 0;  // no shift to test: the plain overlap decides
  std::size_t count = 0;
  for (const std::uint64_t v : a.voxels) {
    const auto axis = [&](int k, std::int64_t d) { return ((static_cast<std::int64_t>((v >> (21 * k)) & 0x1FFFFF) + d) & 0x1FFFFF); };
    const std::uint64_t moved = static_cast<std::uint64_t>(axis(0, sx)) | (static_cast<std::uint64_t>(axis(1, sy)) << 21) |
                                (static_cast<std::uint64_t>(axis(2, sz)) << 42);
    const auto it = B.owner.find(moved);
    count += it != B.owner.end() && it->second == b ? 1 : 0;
  }
  return static_cast<double>(count);
}

// The links of one frame pair that are strong, unambiguous both ways and slow enough to be a static object.
std::vector<Link> accepted_links(const std::vector<Link>& all, const FrameFootprints& A, const FrameFootprints& B, int gap,
                                 const AggregationParams& p) {
  std::unordered_map<std::int32_t, std::vector<const Link*>> by_a, by_b;
  for (const Link& l : all) {
    by_a[l.a.cluster].push_back(&l);
    by_b[l.b.cluster].push_back(&l);
  }
  const auto unrivalled = [&](const Link& l, const std::vector<const Link*>& rivals) {
    for (const Link* r : rivals)
      if (r != &l && !(r->overlap < p.max_runner_up * l.overlap)) return false;
    return true;
  };
  std::vector<Link> out;
  for (const Link& l : all) {
    if (!unrivalled(l, by_a[l.a.cluster]) || !unrivalled(l, by_b[l.b.cluster])) continue;
    const ClusterFootprint& fa = A.clusters[static_cast<std::size_t>(l.a.cluster)];
    const ClusterFootprint& fb = B.clusters[static_cast<std::size_t>(l.b.cluster)];
    const Eigen::Vector3d drift = fb.centroid - fa.centroid;
    // Moving or not: a moving object's clusters overlap better once the later one is shifted back by the drift
    // of their centroids; a parked one's drift comes from the changing view, and shifting only misaligns it.
    const double larger = static_cast<double>(std::max(fa.voxels.size(), fb.voxels.size()));
    const double shifted = shifted_overlap(fa, B, l.b.cluster, drift, p.link_voxel) / larger;
    if (shifted <= l.overlap) {
      const double allowed = std::max(p.max_drift_per_frame, p.max_drift_share * std::max(fa.diagonal, fb.diagonal));
      if (l.overlap >= p.min_overlap && drift.norm() <= allowed * gap) out.push_back(l);
    } else if (p.moving && shifted >= p.min_overlap && drift.norm() <= p.max_moving_drift_per_frame * gap) {
      Link m = l;
      m.overlap = shifted;
      m.moving = true;
      out.push_back(m);
    }
  }
  return out;
}

// Greedy union of the links, strongest first, never putting two clusters of one frame into a track.
std::vector<ObjectTrack> tracks_from_links(std::vector<Link> links, const std::vector<std::size_t>& first_node) {
  std::sort(links.begin(), links.end(), [](const Link& x, const Link& y) {
    if (x.overlap != y.overlap) return x.overlap > y.overlap;
    return std::tie(x.a.frame, x.a.cluster, x.b.frame, x.b.cluster) < std::tie(y.a.frame, y.a.cluster, y.b.frame, y.b.cluster);
  });
  const std::size_t nodes = first_node.back();
  std::vector<std::size_t> parent(nodes);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<std::vector<ClusterRef>> members(nodes);
  const auto node = [&](const ClusterRef& r) { return first_node[r.frame] + static_cast<std::size_t>(r.cluster); };
  const auto root = [&](std::size_t n) {
    while (parent[n] != n) n = parent[n] = parent[parent[n]];
    return n;
  };
  for (const Link& l : links) {
    for (const ClusterRef& r : {l.a, l.b})
      if (members[node(r)].empty() && root(node(r)) == node(r)) members[node(r)] = {r};
    std::size_t ra = root(node(l.a)), rb = root(node(l.b));
    if (ra == rb) continue;
    bool clash = false;
    for (const ClusterRef& x : members[ra])
      for (const ClusterRef& y : members[rb]) clash = clash || x.frame == y.frame;
    if (clash) continue;
    if (ra > rb) std::swap(ra, rb);
    parent[rb] = ra;
    members[ra].insert(members[ra].end(), members[rb].begin(), members[rb].end());
    members[rb].clear();
  }
  std::vector<ObjectTrack> tracks;
  for (std::size_t n = 0; n < nodes; ++n) {
    if (root(n) != n || members[n].size() < 2) continue;
    ObjectTrack t;
    t.members = members[n];
    std::sort(t.members.begin(), t.members.end(), [](const ClusterRef& x, const ClusterRef& y) { return x.frame < y.frame; });
    tracks.push_back(std::move(t));
  }
  std::sort(tracks.begin(), tracks.end(), [](const ObjectTrack& x, const ObjectTrack& y) {
    return std::tie(x.members[0].frame, x.members[0].cluster) < std::tie(y.members[0].frame, y.members[0].cluster);
  });
  return tracks;
}

}  // namespace

ScanClusters gather_clusters(const PointCloud& cloud, std::span<const std::int32_t> labels, const Eigen::Isometry3d& pose) {
  check_per_point_size(labels.size(), cloud.size(), "labels");
  if (!pose.matrix().allFinite()) throw Error("the frame's pose is not finite");
  ScanClusters out;
  out.pose = pose;
  std::int32_t clusters = 0;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < cache::kGroundLabel)
      throw Error("label " + std::to_string(labels[i]) + " of point " + std::to_string(i) + " is not -2 (ground), -1 (noise) or a cluster id");
    clusters = std::max(clusters, labels[i] + 1);
  }
  const auto finite = [&](std::size_t i) { return std::isfinite(cloud.x[i]) && std::isfinite(cloud.y[i]) && std::isfinite(cloud.z[i]); };
  out.offsets.assign(static_cast<std::size_t>(clusters) + 1, 0);
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] >= 0 && finite(i)) ++out.offsets[static_cast<std::size_t>(labels[i]) + 1];
  for (std::size_t c = 0; c < static_cast<std::size_t>(clusters); ++c) out.offsets[c + 1] += out.offsets[c];
  out.points.resize(out.offsets.back());
  std::vector<std::uint32_t> fill(out.offsets.begin(), out.offsets.end() - 1);
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || !finite(i)) continue;
    const std::uint32_t k = fill[static_cast<std::size_t>(labels[i])]++;
    out.points.x[k] = cloud.x[i], out.points.y[k] = cloud.y[i], out.points.z[k] = cloud.z[i], out.points.intensity[k] = cloud.intensity[i];
  }
  return out;
}

std::vector<ObjectTrack> link_object_tracks(std::span<const ScanClusters> frames, const AggregationParams& params) {
  params.validate();
  if (!params.enabled()) return {};
  std::vector<FrameFootprints> prints;
  std::vector<std::size_t> first_node{0};
  for (const ScanClusters& f : frames) {
    prints.push_back(footprints_of(f, params.link_voxel));
    first_node.push_back(first_node.back() + prints.back().clusters.size());
  }
  std::vector<Link> links;
  for (std::size_t a = 0; a < frames.size(); ++a)
    for (std::size_t b = a + 1; b < frames.size() && b <= a + static_cast<std::size_t>(params.window); ++b) {
      const auto kept = accepted_links(overlaps(prints[a], prints[b], static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b)), prints[a], prints[b],
                                       static_cast<int>(b - a), params);
      links.insert(links.end(), kept.begin(), kept.end());
    }
  // Static tracks first; moving ones from the clusters left over.
  std::vector<Link> still, moving;
  for (const Link& l : links) (l.moving ? moving : still).push_back(l);
  std::vector<ObjectTrack> tracks = tracks_from_links(std::move(still), first_node);
  if (!moving.empty()) {
    std::vector<char> taken(first_node.back(), 0);
    for (const ObjectTrack& t : tracks)
      for (const ClusterRef& m : t.members) taken[first_node[m.frame] + static_cast<std::size_t>(m.cluster)] = 1;
    std::erase_if(moving, [&](const Link& l) {
      return taken[first_node[l.a.frame] + static_cast<std::size_t>(l.a.cluster)] || taken[first_node[l.b.frame] + static_cast<std::size_t>(l.b.cluster)];
    });
    for (ObjectTrack& t : tracks_from_links(std::move(moving), first_node)) {
      t.moving = true;
      tracks.push_back(std::move(t));
    }
  }
  for (ObjectTrack& t : tracks)
    for (const ClusterRef& m : t.members) t.centroids.push_back(prints[m.frame].clusters[static_cast<std::size_t>(m.cluster)].centroid);
  return tracks;
}

namespace {

std::vector<ScanClusters> gather_all(std::span<const SequenceFrame> frames) {
  std::vector<ScanClusters> out;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    if (!frames[f].cloud) throw Error("aggregation frame " + std::to_string(f) + " has no cloud");
    try {
      out.push_back(gather_clusters(*frames[f].cloud, frames[f].labels, frames[f].pose));
    } catch (const Error& e) {
      throw Error("aggregation frame " + std::to_string(f) + ": " + e.message());
    }
  }
  return out;
}

}  // namespace

std::vector<ObjectTrack> link_object_tracks(std::span<const SequenceFrame> frames, const AggregationParams& params) {
  params.validate();
  const std::vector<ScanClusters> clusters = gather_all(frames);
  return link_object_tracks(std::span<const ScanClusters>(clusters), params);
}

namespace {

std::size_t cluster_size(const ScanClusters& f, std::int32_t c) { return f.offsets[static_cast<std::size_t>(c) + 1] - f.offsets[static_cast<std::size_t>(c)]; }

// The reference member of a track: the one with most points (the earliest of equals).
std::size_t reference_member(const ObjectTrack& t, std::span<const ScanClusters> frames) {
  std::size_t best = 0;
  for (std::size_t m = 1; m < t.members.size(); ++m)
    if (cluster_size(frames[t.members[m].frame], t.members[m].cluster) > cluster_size(frames[t.members[best].frame], t.members[best].cluster)) best = m;
  return best;
}

// A cluster's points in the world, bird's-eye.
std::vector<Eigen::Vector2d> world_bev(const ScanClusters& f, std::int32_t cluster) {
  std::vector<Eigen::Vector2d> out;
  for (std::size_t i = f.offsets[static_cast<std::size_t>(cluster)]; i < f.offsets[static_cast<std::size_t>(cluster) + 1]; ++i)
    out.push_back((f.pose * point_of(f.points, i)).head<2>());
  return out;
}

// The diagonal of the points' bird's-eye bounding box, m.
double bev_diagonal(const std::vector<Eigen::Vector2d>& points) {
  if (points.empty()) return 0;
  Eigen::Vector2d lo = points.front(), hi = points.front();
  for (const Eigen::Vector2d& q : points) lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  return (hi - lo).norm();
}

// Where each member's object is relative to the reference's, in the world (members' order): zero for a static
// track; for a moving one the centroid difference, its bird's-eye part refined by ICP against the reference's
// points when moving_alignment is icp and the reference spans icp_min_diagonal. These offsets align the scans
// before the union and move its box back.
std::vector<Eigen::Vector3d> member_offsets(const ObjectTrack& t, const ClusterRef& reference, std::span<const ScanClusters> frames,
                                            const AggregationParams& p) {
  std::vector<Eigen::Vector3d> out(t.members.size(), Eigen::Vector3d::Zero());
  if (!t.moving) return out;
  Eigen::Vector3d at_reference = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < t.members.size(); ++k)
    if (t.members[k] == reference) at_reference = t.centroids[k];
  std::vector<Eigen::Vector2d> fixed;
  if (p.moving_alignment == "icp") fixed = world_bev(frames[reference.frame], reference.cluster);
  const bool refine = p.moving_alignment == "icp" && bev_diagonal(fixed) >= p.icp_min_diagonal;
  const BevAligner aligner(refine ? fixed : std::vector<Eigen::Vector2d>{});
  for (std::size_t k = 0; k < t.members.size(); ++k) {
    out[k] = t.centroids[k] - at_reference;
    if (!refine || t.members[k] == reference) continue;
    out[k].head<2>() = aligner.align(world_bev(frames[t.members[k].frame], t.members[k].cluster), out[k].head<2>());
  }
  return out;
}

// Cells of a box-shaped grid over the points of one union (a dense index: the union spans a few metres, so its
// grid is small and a lookup is an array access, where hashing every point would cost more than the fit).
class LocalGrid {
 public:
  // `flat`: one cell over the whole z range (bird's-eye columns).
  LocalGrid(const PointCloud& points, double cell, bool flat = false) : cell_(cell) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max()), hi = -lo;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d p(points.x[i], points.y[i], points.z[i]);
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    origin_ = lo;
    for (int k = 0; k < 3; ++k) size_[k] = points.empty() ? 1 : static_cast<std::int64_t>(std::floor((hi[k] - lo[k]) / cell)) + 1;
    if (flat) size_[2] = 1, origin_.z() = 0;
  }
  std::int64_t cells() const { return size_[0] * size_[1] * size_[2]; }
  std::int64_t index(float x, float y, float z) const {
    const auto axis = [&](float v, int k) {
      return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((static_cast<double>(v) - origin_[k]) / cell_)), 0, size_[k] - 1);
    };
    return (axis(x, 0) * size_[1] + axis(y, 1)) * size_[2] + axis(z, 2);
  }

 private:
  double cell_;
  Eigen::Vector3d origin_;
  std::int64_t size_[3] = {1, 1, 1};
};

// The track's union in the reference frame: every member's points moved there (the reference's first, then the
// others by frame, so the result does not depend on threads), kept where at least min_support members have points
// in the same link voxel, then the lowest and highest point of each union_voxel column. Voxels and columns are
// cells of grids over the union itself.
PointCloud track_union(const ObjectTrack& t, const ClusterRef& own, const std::vector<Eigen::Vector3d>& offsets,
                       std::span<const ScanClusters> frames, const AggregationParams& p) {
  const Eigen::Isometry3d to_ref = frames[own.frame].pose.inverse();
  std::vector<ClusterRef> order{own};
  std::vector<Eigen::Vector3d> order_offset{Eigen::Vector3d::Zero()};
  for (std::size_t k = 0; k < t.members.size(); ++k)
    if (!(t.members[k] == own)) order.push_back(t.members[k]), order_offset.push_back(offsets[k]);
  std::size_t total = 0;
  for (const ClusterRef& m : order) total += cluster_size(frames[m.frame], m.cluster);
  PointCloud moved;
  moved.reserve(total);
  std::vector<std::uint32_t> member_of;
  member_of.reserve(total);
  for (std::uint32_t k = 0; k < order.size(); ++k) {
    const ScanClusters& f = frames[order[k].frame];
    const Eigen::Isometry3d move = to_ref * Eigen::Translation3d(-order_offset[k]) * f.pose;
    const std::size_t begin = f.offsets[static_cast<std::size_t>(order[k].cluster)], end = f.offsets[static_cast<std::size_t>(order[k].cluster) + 1];
    for (std::size_t i = begin; i < end; ++i) {
      const Eigen::Vector3d q = move * point_of(f.points, i);
      moved.push_back(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()), f.points.intensity[i]);
      member_of.push_back(k);
    }
  }
  const LocalGrid votes_grid(moved, p.link_voxel), columns(moved, p.union_voxel, /*flat=*/true);
  // Members per vote cell: counted once per member (the points come member by member).
  std::vector<std::uint32_t> last(static_cast<std::size_t>(votes_grid.cells()), std::numeric_limits<std::uint32_t>::max());
  std::vector<int> support(last.size(), 0);
  std::vector<std::int64_t> cell_of(moved.size());
  for (std::size_t j = 0; j < moved.size(); ++j) {
    cell_of[j] = votes_grid.index(moved.x[j], moved.y[j], moved.z[j]);
    const auto c = static_cast<std::size_t>(cell_of[j]);
    if (last[c] != member_of[j]) last[c] = member_of[j], ++support[c];
  }
  // Thinning in the bird's-eye view, where the box is fitted: per union_voxel column, the lowest and the highest
  // supported point, so the z extent stays exact while a long track's union stays a few hundred points.
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> lowest(static_cast<std::size_t>(columns.cells()), kNone), highest(lowest.size(), kNone);
  std::vector<std::uint32_t> first_seen;  // columns in the order their first point came
  for (std::size_t j = 0; j < moved.size(); ++j) {
    if (support[static_cast<std::size_t>(cell_of[j])] < p.min_support) continue;
    const auto c = static_cast<std::size_t>(columns.index(moved.x[j], moved.y[j], 0.0F));
    const auto index = static_cast<std::uint32_t>(j);
    if (lowest[c] == kNone) {
      lowest[c] = highest[c] = index;
      first_seen.push_back(static_cast<std::uint32_t>(c));
      continue;
    }
    if (moved.z[j] < moved.z[lowest[c]]) lowest[c] = index;
    if (moved.z[j] > moved.z[highest[c]]) highest[c] = index;
  }
  PointCloud out;
  out.reserve(2 * first_seen.size());
  for (const std::uint32_t c : first_seen)
    for (const std::uint32_t j : {lowest[c], highest[c]}) {
      if (j == highest[c] && highest[c] == lowest[c]) continue;
      out.push_back(moved.x[j], moved.y[j], moved.z[j], moved.intensity[j]);
    }
  return out;
}

// A box whose long side is at least this many times its short side has a heading worth comparing.
constexpr double kHeadingAspect = 1.5;

void replace_record(FrameBoxes& boxes, std::int32_t cluster, cache::BoxRecord record) {
  cache::BoxRecord& old = boxes.records.at(static_cast<std::size_t>(cluster));
  if (--boxes.tag_counts[old.tag] == 0) boxes.tag_counts.erase(old.tag);
  boxes.accepted -= old.accepted() ? 1 : 0;
  record.cluster = cluster;
  ++boxes.tag_counts[record.tag];
  boxes.accepted += record.accepted() ? 1 : 0;
  old = std::move(record);
}

}  // namespace

AggregationStats aggregate_boxes(std::span<ScanClusters> frames, FrameBoxer& boxer, const AggregationParams& params) {
  AggregationStats stats;
  auto t0 = std::chrono::steady_clock::now();
  stats.tracks = link_object_tracks(std::span<const ScanClusters>(frames.data(), frames.size()), params);
  stats.ms_link = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  for (const ObjectTrack& t : stats.tracks) {
    const ClusterRef own = t.members[reference_member(t, frames)];
    ScanClusters& ref = frames[own.frame];
    if (ref.boxes.records.size() != ref.clusters() || ref.boxes.ground_z.size() != ref.clusters())
      throw Error("aggregation frame " + std::to_string(own.frame) + " has " + std::to_string(ref.boxes.records.size()) + " box records for " +
                  std::to_string(ref.clusters()) + " clusters");
    const std::vector<Eigen::Vector3d> offsets = member_offsets(t, own, frames, params);
    const PointCloud points = track_union(t, own, offsets, frames, params);
    cache::BoxRecord record = points.empty() ? ref.boxes.records[static_cast<std::size_t>(own.cluster)]
                                             : boxer.box_points(points, own.cluster, ref.boxes.ground_z[static_cast<std::size_t>(own.cluster)]);
    record.aggregated_frames = static_cast<std::uint32_t>(t.members.size());
    // A union the filters reject while a member's own cluster passed them is taken for a bad association (a
    // neighbour that stayed merged in several scans makes it too big): the members keep their own boxes.
    bool member_accepted = false;
    for (const ClusterRef& m : t.members) member_accepted = member_accepted || frames[m.frame].boxes.records.at(static_cast<std::size_t>(m.cluster)).accepted();
    if (!record.accepted() && member_accepted) {
      ++stats.refused;
      continue;
    }
    // Only an elongated own box has a heading to compare with (a walker's round outline gives any yaw).
    const cache::BoxRecord& own_record = ref.boxes.records[static_cast<std::size_t>(own.cluster)];
    const Box3D& own_box = own_record.box;
    const bool has_heading = std::max(own_box.l, own_box.w) >= kHeadingAspect * std::min(own_box.l, own_box.w);
    if (params.max_turn_deg > 0 && own_record.accepted() && has_heading &&
        yaw_error_mod90_deg(record.box.yaw, own_box.yaw) > params.max_turn_deg) {
      ++stats.refused;
      continue;
    }
    ++stats.written;
    for (std::size_t k = 0; k < t.members.size(); ++k) {
      const ClusterRef& m = t.members[k];
      cache::BoxRecord moved = record;
      moved.box = move_box(record.box, Eigen::Isometry3d(Eigen::Translation3d(offsets[k])) * ref.pose, frames[m.frame].pose);
      replace_record(frames[m.frame].boxes, m.cluster, std::move(moved));
    }
  }
  stats.ms_union = ms_since(t0);
  return stats;
}

AggregatedBoxes aggregate_boxes(std::span<const SequenceFrame> frames, FrameBoxer& boxer, const AggregationParams& params) {
  params.validate();
  std::vector<ScanClusters> clusters = gather_all(frames);
  for (std::size_t f = 0; f < frames.size(); ++f) clusters[f].boxes = boxer.run(*frames[f].cloud, frames[f].labels);
  AggregatedBoxes out;
  out.stats = aggregate_boxes(std::span<ScanClusters>(clusters), boxer, params);
  for (ScanClusters& c : clusters) out.frames.push_back(std::move(c.boxes));
  return out;
}

}  // namespace psa::preprocess
