#include "psa/preprocess/ground/patchworkpp.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <numeric>

#include "psa/common/error.hpp"
#include "psa/preprocess/ground/ransac_refine.hpp"

namespace psa::preprocess {
namespace {

constexpr std::uint32_t kNoPatch = std::numeric_limits<std::uint32_t>::max();

// Plane through a set of points by PCA: normal = eigenvector of the smallest covariance eigenvalue,
// flipped to point up; features as Patchwork++ defines them.
struct Plane {
  Eigen::Vector3d normal{0, 0, 1};
  Eigen::Vector3d mean{0, 0, 0};
  Eigen::Vector3d eig_desc{0, 0, 0};  // covariance eigenvalues, descending (the "singular values")
  double d = 0;                       // n.p + d = 0 on the plane
  double dist(float x, float y, float z) const { return normal.x() * x + normal.y() * y + normal.z() * z + d; }
};

// Accumulates first and second moments in double (coordinates are metres up to ~100, so no cancellation).
struct Moments {
  double n = 0, sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
  void add(double x, double y, double z) {
    n += 1;
    sx += x, sy += y, sz += z;
    sxx += x * x, sxy += x * y, sxz += x * z, syy += y * y, syz += y * z, szz += z * z;
  }
  Plane fit() const {
    Plane p;
    if (n <= 0) return p;
    p.mean = {sx / n, sy / n, sz / n};
    // Sample covariance (divides by n - 1, as the upstream Eigen implementation does).
    const double den = n > 1 ? n - 1 : 1;
    Eigen::Matrix3d c;
    c(0, 0) = (sxx - sx * p.mean.x()) / den;
    c(0, 1) = c(1, 0) = (sxy - sx * p.mean.y()) / den;
    c(0, 2) = c(2, 0) = (sxz - sx * p.mean.z()) / den;
    c(1, 1) = (syy - sy * p.mean.y()) / den;
    c(1, 2) = c(2, 1) = (syz - sy * p.mean.z()) / den;
    c(2, 2) = (szz - sz * p.mean.z()) / den;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(c);
    const Eigen::Vector3d ev = es.eigenvalues();  // ascending
    p.eig_desc = {std::max(ev(2), 0.0), std::max(ev(1), 0.0), std::max(ev(0), 0.0)};
    p.normal = es.eigenvectors().col(0);
    if (p.normal.z() < 0) p.normal = -p.normal;
    p.d = -p.normal.dot(p.mean);
    return p;
  }
};

// Maps a finite float to an unsigned integer with the same order (IEEE-754 sign-magnitude to two's order).
std::uint32_t sortable_bits(float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}

void mean_std(const std::vector<double>& v, double& mean, double& stdev) {
  mean = stdev = 0;
  if (v.size() <= 1) return;  // upstream leaves both at zero for 0 or 1 samples
  mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  double acc = 0;
  for (double x : v) acc += (x - mean) * (x - mean);
  stdev = std::sqrt(acc / (v.size() - 1));
}

}  // namespace

// Work buffers reused across frames: first-touch page faults are expensive on these machines.
struct PatchworkPP::Impl {
  // Concentric zone model geometry.
  std::vector<double> zone_min;      // start radius of each zone, plus max_range at the end
  std::vector<double> ring_size, sector_size;
  std::vector<std::uint32_t> zone_first_patch;  // linear id of (zone, 0, 0)
  std::uint32_t num_patches = 0;

  std::vector<std::uint32_t> patch_of;     // per point
  std::vector<std::uint32_t> patch_begin;  // counting-sort offsets, num_patches + 1
  std::vector<std::uint32_t> order;        // point indices grouped by patch
  // The current patch, sorted by z (structure of arrays).
  std::vector<float> px, py, pz;
  std::vector<std::uint32_t> pi;
  std::vector<std::uint32_t> perm;
  std::vector<std::uint64_t> keys;
  std::vector<std::uint8_t> inlier;

  struct Candidate {
    double flatness, line_variable;
    std::uint32_t begin, end;  // range in candidate_points
  };
  std::vector<Candidate> candidates;
  std::vector<std::uint32_t> candidate_points;
  std::vector<double> ring_flatness;

  // This frame's elevation and flatness of the accepted near-ring patches, per ring of interest (A-GLE).
  struct RingStatistics {
    std::vector<std::vector<double>> elevation, flatness;
  };
  // What one patch's decision needs besides the patch: where it lies and the adaptive thresholds.
  struct PatchPlace {
    int zone = 0, concentric = 0;  // zone and ring counted from the sensor over all zones
    double sensor_height = 0;
    const std::vector<double>* elevation_thr = nullptr;
    const std::vector<double>* flatness_thr = nullptr;
  };

  std::uint32_t patch_id(int zone, int ring, int sector, int sectors) const {
    return zone_first_patch[zone] + static_cast<std::uint32_t>(ring * sectors + sector);
  }
  void bin_points(const PointCloud& cloud, const PatchworkppParams& params, double sensor_height, std::vector<GroundReason>& reason);
  void segment_patch(const PointCloud& cloud, std::uint32_t id, const PatchworkppParams& params, const PatchPlace& place,
                     RingStatistics& fresh, std::vector<GroundReason>& reason);
  std::size_t gather_patch(const PointCloud& cloud, std::uint32_t begin, std::uint32_t count);
  Plane seed_plane(const PatchworkppParams& params, const PatchPlace& place, std::size_t len, double threshold) const;
  std::size_t remove_vertical(const PatchworkppParams& params, const PatchPlace& place, std::size_t len, std::vector<GroundReason>& reason);
  Plane fit_ground(const PatchworkppParams& params, const PatchPlace& place, std::size_t len, std::vector<GroundReason>& reason);
  void judge_patch(const Plane& plane, const PatchworkppParams& params, const PatchPlace& place, std::size_t len,
                   RingStatistics& fresh, std::vector<GroundReason>& reason);
  void revert_flat_candidates(const PatchworkppParams& params, std::vector<GroundReason>& reason) const;
};

// Every point once: non-finite, reflected noise, out of range, or its patch id; then the points grouped by patch
// (a counting sort into `order`).
void PatchworkPP::Impl::bin_points(const PointCloud& cloud, const PatchworkppParams& params, double sensor_height,
                                   std::vector<GroundReason>& reason) {
  const std::size_t n = cloud.size();
  const double rnr_z = -sensor_height - 0.8;
  const double rnr_slope = std::tan(params.rnr_ver_angle_thr * std::numbers::pi / 180.0);
  const double min_r2 = params.min_range * params.min_range, max_r2 = params.max_range * params.max_range;
  patch_of.resize(n);
  patch_begin.assign(num_patches + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    patch_of[i] = kNoPatch;
    const float x = cloud.x[i], y = cloud.y[i], z = cloud.z[i];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
      reason[i] = GroundReason::nonfinite;
      continue;
    }
    const double r2 = double(x) * x + double(y) * y;
    if (params.enable_rnr && z < rnr_z) {
      // atan2(z, r) < thr  <=>  z < r * tan(thr) for thr in (-90, 0) deg; avoids an atan2 per point.
      const double r = std::sqrt(r2);
      if (z < r * rnr_slope && cloud.intensity[i] < params.rnr_intensity_thr) {
        reason[i] = GroundReason::reflected_noise;
        continue;
      }
    }
    if (!(r2 > min_r2 && r2 <= max_r2)) {
      reason[i] = GroundReason::out_of_range;
      continue;
    }
    const double r = std::sqrt(r2);
    int zone = 0;
    while (zone + 1 < params.num_zones && r >= zone_min[zone + 1]) ++zone;
    double theta = std::atan2(double(y), double(x));
    if (theta < 0) theta += 2 * std::numbers::pi;
    const int rings = params.num_rings_each_zone[zone], sectors = params.num_sectors_each_zone[zone];
    const int ring = std::min(static_cast<int>((r - zone_min[zone]) / ring_size[zone]), rings - 1);
    const int sector = std::min(static_cast<int>(theta / sector_size[zone]), sectors - 1);
    const std::uint32_t id = patch_id(zone, ring, sector, sectors);
    patch_of[i] = id;
    ++patch_begin[id + 1];
  }
  for (std::uint32_t p = 0; p < num_patches; ++p) patch_begin[p + 1] += patch_begin[p];
  order.resize(patch_begin[num_patches]);
  std::vector<std::uint32_t>& cursor = perm;  // reused as a scratch cursor array
  cursor.assign(patch_begin.begin(), patch_begin.end() - 1);
  for (std::size_t i = 0; i < n; ++i)
    if (patch_of[i] != kNoPatch) order[cursor[patch_of[i]]++] = static_cast<std::uint32_t>(i);
}

// One patch: too sparse, or gathered, stripped of vertical structure (R-VPF, first zone), fitted (R-GPF) and
// judged (GLE / A-GLE).
void PatchworkPP::Impl::segment_patch(const PointCloud& cloud, std::uint32_t id, const PatchworkppParams& params,
                                      const PatchPlace& place, RingStatistics& fresh, std::vector<GroundReason>& reason) {
  const std::uint32_t begin = patch_begin[id], end = patch_begin[id + 1];
  const std::uint32_t count = end - begin;
  if (count == 0) return;
  if (count < static_cast<std::uint32_t>(params.num_min_pts)) {
    for (std::uint32_t k = begin; k < end; ++k) reason[order[k]] = GroundReason::sparse_patch;
    return;
  }
  std::size_t len = gather_patch(cloud, begin, count);
  if (place.zone == 0 && params.enable_rvpf) len = remove_vertical(params, place, len, reason);
  const Plane ground = fit_ground(params, place, len, reason);
  judge_patch(ground, params, place, len, fresh, reason);
}

// The patch's points sorted by z, ties by point index (deterministic), into px/py/pz/pi. Sorting one 64-bit key
// per point (order-preserving bits of z, then the index) is several times faster than an indirect comparator.
std::size_t PatchworkPP::Impl::gather_patch(const PointCloud& cloud, std::uint32_t begin, std::uint32_t count) {
  keys.resize(count);
  for (std::uint32_t k = 0; k < count; ++k) {
    const std::uint32_t i = order[begin + k];
    keys[k] = (std::uint64_t{sortable_bits(cloud.z[i])} << 32) | i;
  }
  std::sort(keys.begin(), keys.end());
  px.resize(count), py.resize(count), pz.resize(count), pi.resize(count);
  for (std::uint32_t k = 0; k < count; ++k) {
    const auto i = static_cast<std::uint32_t>(keys[k]);
    px[k] = cloud.x[i], py[k] = cloud.y[i], pz[k] = cloud.z[i], pi[k] = i;
  }
  return count;
}

// The plane through the seeds: the points below the lowest-point representative (LPR) + threshold; the patch is
// sorted, so they form a prefix.
Plane PatchworkPP::Impl::seed_plane(const PatchworkppParams& params, const PatchPlace& place, std::size_t len, double threshold) const {
  std::size_t start = 0;
  if (place.zone == 0) {
    const double skip_below = params.adaptive_seed_selection_margin * place.sensor_height;
    while (start < len && pz[start] < skip_below) ++start;
  }
  double sum = 0;
  std::size_t lowest = 0;
  for (std::size_t k = start; k < len && lowest < static_cast<std::size_t>(params.num_lpr); ++k, ++lowest) sum += pz[k];
  const double lpr = lowest ? sum / lowest : 0.0;
  Moments seeds;
  for (std::size_t k = 0; k < len && pz[k] < lpr + threshold; ++k) seeds.add(px[k], py[k], pz[k]);
  return seeds.fit();
}

// R-VPF: peels vertical structures near the sensor off before the ground is fitted; the points left.
std::size_t PatchworkPP::Impl::remove_vertical(const PatchworkppParams& params, const PatchPlace& place, std::size_t len,
                                               std::vector<GroundReason>& reason) {
  for (int it = 0; it < params.num_iter; ++it) {
    const Plane wall = seed_plane(params, place, len, params.th_seeds_v);
    if (!(wall.normal.z() < params.uprightness_thr - params.rvpf_uprightness_margin)) break;
    std::size_t kept = 0;
    for (std::size_t k = 0; k < len; ++k) {
      const double dist = wall.dist(px[k], py[k], pz[k]);
      if (dist < params.th_dist_v && dist > -params.th_dist_v) {
        reason[pi[k]] = GroundReason::vertical;
      } else {
        px[kept] = px[k], py[kept] = py[k], pz[kept] = pz[k], pi[kept] = pi[k];
        ++kept;
      }
    }
    len = kept;
  }
  return len;
}

// R-GPF: the seed plane, refitted on its inliers num_iter - 1 times; the last plane splits the patch into
// inliers and points above it.
Plane PatchworkPP::Impl::fit_ground(const PatchworkppParams& params, const PatchPlace& place, std::size_t len,
                                    std::vector<GroundReason>& reason) {
  Plane ground = seed_plane(params, place, len, params.th_seeds);
  for (int it = 0; it + 1 < params.num_iter; ++it) {
    Moments inliers;
    for (std::size_t k = 0; k < len; ++k)
      if (ground.dist(px[k], py[k], pz[k]) < params.th_dist) inliers.add(px[k], py[k], pz[k]);
    ground = inliers.fit();
  }
  inlier.resize(len);
  for (std::size_t k = 0; k < len; ++k) {
    const bool in = ground.dist(px[k], py[k], pz[k]) < params.th_dist;
    inlier[k] = in;
    if (!in) reason[pi[k]] = GroundReason::above_plane;
  }
  return ground;
}

// GLE / A-GLE: whether the patch's inliers are ground, rejected, or (elevated but maybe flat enough) a TGR
// candidate of this ring.
void PatchworkPP::Impl::judge_patch(const Plane& plane, const PatchworkppParams& params, const PatchPlace& place, std::size_t len,
                                    RingStatistics& fresh, std::vector<GroundReason>& reason) {
  const double uprightness = plane.normal.z();
  const double elevation = plane.mean.z();
  const double flatness = plane.eig_desc(2);
  const double line_variable = plane.eig_desc(1) != 0 ? plane.eig_desc(0) / plane.eig_desc(1) : std::numeric_limits<double>::max();
  const double heading = plane.mean.dot(plane.normal);
  const int ring = place.concentric;
  const bool upright = uprightness > params.uprightness_thr;
  const bool near = ring < params.num_rings_of_interest;
  const bool not_elevated = near && elevation < (*place.elevation_thr)[ring];
  const bool flat = near && flatness < (*place.flatness_thr)[ring];
  if (upright && not_elevated && near) {
    fresh.elevation[ring].push_back(elevation);
    fresh.flatness[ring].push_back(flatness);
    ring_flatness.push_back(flatness);
  }
  auto mark_inliers = [&](GroundReason r) {
    for (std::size_t k = 0; k < len; ++k)
      if (inlier[k]) reason[pi[k]] = r;
  };
  if (!upright) {
    mark_inliers(GroundReason::rejected_patch);
  } else if (!near) {
    mark_inliers(GroundReason::ground);
  } else if (!(heading < 0.0)) {
    mark_inliers(GroundReason::rejected_patch);
  } else if (not_elevated || flat) {
    mark_inliers(GroundReason::ground);
  } else {
    const auto begin = static_cast<std::uint32_t>(candidate_points.size());
    for (std::size_t k = 0; k < len; ++k)
      if (inlier[k]) candidate_points.push_back(pi[k]);
    candidates.push_back({flatness, line_variable, begin, static_cast<std::uint32_t>(candidate_points.size())});
    mark_inliers(GroundReason::rejected_patch);  // until TGR reverts it
  }
}

// TGR: reverts elevated but flat-enough near patches, relative to this ring's flatness statistics.
void PatchworkPP::Impl::revert_flat_candidates(const PatchworkppParams& params, std::vector<GroundReason>& reason) const {
  if (candidates.empty() || !params.enable_tgr) return;
  double mean = 0, stdev = 0;
  mean_std(ring_flatness, mean, stdev);
  const double mu = mean + 1.5 * stdev;
  for (const auto& c : candidates) {
    double p_flat = 1.0 / (1.0 + std::exp((c.flatness - mu) / (mu / 10)));
    if (c.end - c.begin > 1500 && c.flatness < params.th_dist * params.th_dist) p_flat = 1.0;
    const double p_line = c.line_variable > 8.0 ? 0.0 : 1.0;
    if (p_line * p_flat > 0.5)
      for (std::uint32_t k = c.begin; k < c.end; ++k) reason[candidate_points[k]] = GroundReason::ground;
  }
}

void PatchworkPP::ImplDeleter::operator()(Impl* p) const { delete p; }

PatchworkPP::PatchworkPP(PatchworkppParams params) : params_(std::move(params)), impl_(new Impl) {
  params_.validate();
  reset();
  Impl& m = *impl_;
  const double mn = params_.min_range, mx = params_.max_range;
  m.zone_min = {mn, (7 * mn + mx) / 8, (3 * mn + mx) / 4, (mn + mx) / 2, mx};
  std::uint32_t first = 0;
  for (int z = 0; z < params_.num_zones; ++z) {
    m.ring_size.push_back((m.zone_min[z + 1] - m.zone_min[z]) / params_.num_rings_each_zone[z]);
    m.sector_size.push_back(2 * std::numbers::pi / params_.num_sectors_each_zone[z]);
    m.zone_first_patch.push_back(first);
    first += static_cast<std::uint32_t>(params_.num_rings_each_zone[z] * params_.num_sectors_each_zone[z]);
  }
  m.num_patches = first;
}

void PatchworkPP::reset() {
  sensor_height_ = params_.sensor_height;
  elevation_thr_ = params_.elevation_thr;
  flatness_thr_ = params_.flatness_thr;
  elevation_hist_.assign(params_.num_rings_of_interest, {});
  flatness_hist_.assign(params_.num_rings_of_interest, {});
}

GroundSegmentation PatchworkPP::estimate(const PointCloud& cloud) {
  GroundSegmentation out;
  estimate(cloud, out);
  return out;
}

void PatchworkPP::estimate(const PointCloud& cloud, GroundSegmentation& out) {
  cloud.check_consistent();
  if (cloud.size() >= kNoPatch) throw Error("cloud has " + std::to_string(cloud.size()) + " points, too many");
  if (stateless_) reset();
  const PatchworkppParams& params = params_;
  Impl& scratch = *impl_;
  out.sensor_height_used = sensor_height_;
  out.reason.assign(cloud.size(), GroundReason::rejected_patch);
  auto& reason = out.reason;

  // 1. Every point into its patch of the concentric zone model.
  scratch.bin_points(cloud, params, sensor_height_, reason);

  // 2. Patches in zone, ring, sector order; TGR after each ring.
  Impl::RingStatistics fresh{std::vector<std::vector<double>>(params.num_rings_of_interest),
                             std::vector<std::vector<double>>(params.num_rings_of_interest)};
  Impl::PatchPlace place{0, 0, sensor_height_, &elevation_thr_, &flatness_thr_};
  for (place.zone = 0; place.zone < params.num_zones; ++place.zone) {
    const int rings = params.num_rings_each_zone[place.zone], sectors = params.num_sectors_each_zone[place.zone];
    for (int ring = 0; ring < rings; ++ring, ++place.concentric) {
      scratch.candidates.clear();
      scratch.candidate_points.clear();
      scratch.ring_flatness.clear();
      for (int sector = 0; sector < sectors; ++sector)
        scratch.segment_patch(cloud, scratch.patch_id(place.zone, ring, sector, sectors), params, place, fresh, reason);
      scratch.revert_flat_candidates(params, reason);
    }
  }

  // 3. A-GLE: fold this frame's near-ring statistics into the thresholds for the next frame.
  for (int r = 0; r < params.num_rings_of_interest; ++r) {
    elevation_hist_[r].insert(elevation_hist_[r].end(), fresh.elevation[r].begin(), fresh.elevation[r].end());
    flatness_hist_[r].insert(flatness_hist_[r].end(), fresh.flatness[r].begin(), fresh.flatness[r].end());
  }
  update_thresholds();

  // 4. Optional RANSAC refinement (Waymo in the reference code), then the index lists.
  if (params.refine) ransac_refine_ground(cloud, out.sensor_height_used, params, reason);
  out.ground.clear();
  out.nonground.clear();
  for (std::size_t i = 0; i < cloud.size(); ++i)
    (reason[i] == GroundReason::ground ? out.ground : out.nonground).push_back(static_cast<std::uint32_t>(i));
}

void PatchworkPP::update_thresholds() {
  const PatchworkppParams& P = params_;
  for (int r = 0; r < P.num_rings_of_interest; ++r) {
    // One sample gives no spread (and upstream then yields mean 0, i.e. a sensor height of 0): wait for two.
    auto& eh = elevation_hist_[r];
    if (eh.size() >= 2) {
      double mean, stdev;
      mean_std(eh, mean, stdev);
      if (r == 0) {
        elevation_thr_[r] = mean + 3 * stdev;
        if (P.adapt_sensor_height) sensor_height_ = -mean;
      } else {
        elevation_thr_[r] = mean + 2 * stdev;
      }
      if (eh.size() > static_cast<std::size_t>(P.max_elevation_storage))
        eh.erase(eh.begin(), eh.end() - P.max_elevation_storage);
    }
    auto& fh = flatness_hist_[r];
    if (fh.size() >= 2) {
      double mean, stdev;
      mean_std(fh, mean, stdev);
      flatness_thr_[r] = mean + stdev;
      if (fh.size() > static_cast<std::size_t>(P.max_flatness_storage))
        fh.erase(fh.begin(), fh.end() - P.max_flatness_storage);
    }
  }
}

}  // namespace psa::preprocess
