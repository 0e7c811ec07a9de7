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
};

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
  const PatchworkppParams& P = params_;
  Impl& m = *impl_;
  const std::size_t n = cloud.size();
  out.sensor_height_used = sensor_height_;
  out.reason.assign(n, GroundReason::rejected_patch);
  auto& reason = out.reason;

  // 1. Classify every point once: non-finite, reflected noise, out of range, or its patch id.
  const double rnr_z = -sensor_height_ - 0.8;
  const double rnr_slope = std::tan(P.rnr_ver_angle_thr * std::numbers::pi / 180.0);
  const double min_r2 = P.min_range * P.min_range, max_r2 = P.max_range * P.max_range;
  m.patch_of.resize(n);
  m.patch_begin.assign(m.num_patches + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    m.patch_of[i] = kNoPatch;
    const float x = cloud.x[i], y = cloud.y[i], z = cloud.z[i];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
      reason[i] = GroundReason::nonfinite;
      continue;
    }
    const double r2 = double(x) * x + double(y) * y;
    if (P.enable_rnr && z < rnr_z) {
      // atan2(z, r) < thr  <=>  z < r * tan(thr) for thr in (-90, 0) deg; avoids an atan2 per point.
      const double r = std::sqrt(r2);
      if (z < r * rnr_slope && cloud.intensity[i] < P.rnr_intensity_thr) {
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
    while (zone + 1 < P.num_zones && r >= m.zone_min[zone + 1]) ++zone;
    double theta = std::atan2(double(y), double(x));
    if (theta < 0) theta += 2 * std::numbers::pi;
    const int rings = P.num_rings_each_zone[zone], sectors = P.num_sectors_each_zone[zone];
    const int ring = std::min(static_cast<int>((r - m.zone_min[zone]) / m.ring_size[zone]), rings - 1);
    const int sector = std::min(static_cast<int>(theta / m.sector_size[zone]), sectors - 1);
    const std::uint32_t id = m.zone_first_patch[zone] + static_cast<std::uint32_t>(ring * sectors + sector);
    m.patch_of[i] = id;
    ++m.patch_begin[id + 1];
  }
  for (std::uint32_t p = 0; p < m.num_patches; ++p) m.patch_begin[p + 1] += m.patch_begin[p];
  m.order.resize(m.patch_begin[m.num_patches]);
  {
    std::vector<std::uint32_t>& cursor = m.perm;  // reused as a scratch cursor array
    cursor.assign(m.patch_begin.begin(), m.patch_begin.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      if (m.patch_of[i] != kNoPatch) m.order[cursor[m.patch_of[i]]++] = static_cast<std::uint32_t>(i);
  }

  // 2. Patches in zone, ring, sector order; TGR after each ring.
  std::vector<std::vector<double>> new_elev(P.num_rings_of_interest), new_flat(P.num_rings_of_interest);
  int concentric = 0;
  for (int zone = 0; zone < P.num_zones; ++zone) {
    const int rings = P.num_rings_each_zone[zone], sectors = P.num_sectors_each_zone[zone];
    for (int ring = 0; ring < rings; ++ring, ++concentric) {
      m.candidates.clear();
      m.candidate_points.clear();
      m.ring_flatness.clear();
      for (int sector = 0; sector < sectors; ++sector) {
        const std::uint32_t id = m.zone_first_patch[zone] + static_cast<std::uint32_t>(ring * sectors + sector);
        const std::uint32_t b = m.patch_begin[id], e = m.patch_begin[id + 1];
        const std::uint32_t cnt = e - b;
        if (cnt == 0) continue;
        if (cnt < static_cast<std::uint32_t>(P.num_min_pts)) {
          for (std::uint32_t k = b; k < e; ++k) reason[m.order[k]] = GroundReason::sparse_patch;
          continue;
        }
        // Gather the patch sorted by z, ties by point index (deterministic). Sorting one 64-bit key per point
        // (order-preserving bits of z, then the index) is several times faster than an indirect comparator.
        m.keys.resize(cnt);
        for (std::uint32_t k = 0; k < cnt; ++k) {
          const std::uint32_t i = m.order[b + k];
          m.keys[k] = (std::uint64_t{sortable_bits(cloud.z[i])} << 32) | i;
        }
        std::sort(m.keys.begin(), m.keys.end());
        m.px.resize(cnt), m.py.resize(cnt), m.pz.resize(cnt), m.pi.resize(cnt);
        for (std::uint32_t k = 0; k < cnt; ++k) {
          const auto i = static_cast<std::uint32_t>(m.keys[k]);
          m.px[k] = cloud.x[i], m.py[k] = cloud.y[i], m.pz[k] = cloud.z[i], m.pi[k] = i;
        }
        std::size_t len = cnt;

        // Seeds are the points below LPR + threshold; the patch is sorted, so they form a prefix.
        auto seed_plane = [&](double th) {
          std::size_t start = 0;
          if (zone == 0) {
            const double skip_below = P.adaptive_seed_selection_margin * sensor_height_;
            while (start < len && m.pz[start] < skip_below) ++start;
          }
          double sum = 0;
          std::size_t c = 0;
          for (std::size_t k = start; k < len && c < static_cast<std::size_t>(P.num_lpr); ++k, ++c) sum += m.pz[k];
          const double lpr = c ? sum / c : 0.0;
          Moments mo;
          for (std::size_t k = 0; k < len && m.pz[k] < lpr + th; ++k) mo.add(m.px[k], m.py[k], m.pz[k]);
          return mo.fit();
        };

        // R-VPF: peel off vertical structures near the sensor before fitting the ground.
        if (zone == 0 && P.enable_rvpf) {
          for (int it = 0; it < P.num_iter; ++it) {
            const Plane v = seed_plane(P.th_seeds_v);
            if (!(v.normal.z() < P.uprightness_thr - P.rvpf_uprightness_margin)) break;
            std::size_t w = 0;
            for (std::size_t k = 0; k < len; ++k) {
              const double dist = v.dist(m.px[k], m.py[k], m.pz[k]);
              if (dist < P.th_dist_v && dist > -P.th_dist_v) {
                reason[m.pi[k]] = GroundReason::vertical;
              } else {
                m.px[w] = m.px[k], m.py[w] = m.py[k], m.pz[w] = m.pz[k], m.pi[w] = m.pi[k];
                ++w;
              }
            }
            len = w;
          }
        }

        // R-GPF: seed plane, then refit on the inliers num_iter - 1 times; the last plane splits the patch.
        Plane g = seed_plane(P.th_seeds);
        for (int it = 0; it + 1 < P.num_iter; ++it) {
          Moments mo;
          for (std::size_t k = 0; k < len; ++k)
            if (g.dist(m.px[k], m.py[k], m.pz[k]) < P.th_dist) mo.add(m.px[k], m.py[k], m.pz[k]);
          g = mo.fit();
        }
        m.inlier.resize(len);
        for (std::size_t k = 0; k < len; ++k) {
          const bool in = g.dist(m.px[k], m.py[k], m.pz[k]) < P.th_dist;
          m.inlier[k] = in;
          if (!in) reason[m.pi[k]] = GroundReason::above_plane;
        }

        // GLE / A-GLE decision.
        const double uprightness = g.normal.z();
        const double elevation = g.mean.z();
        const double flatness = g.eig_desc(2);
        const double line_variable =
            g.eig_desc(1) != 0 ? g.eig_desc(0) / g.eig_desc(1) : std::numeric_limits<double>::max();
        const double heading = g.mean.dot(g.normal);
        const bool upright = uprightness > P.uprightness_thr;
        const bool near = concentric < P.num_rings_of_interest;
        const bool not_elevated = near && elevation < elevation_thr_[concentric];
        const bool flat = near && flatness < flatness_thr_[concentric];
        if (upright && not_elevated && near) {
          new_elev[concentric].push_back(elevation);
          new_flat[concentric].push_back(flatness);
          m.ring_flatness.push_back(flatness);
        }
        auto mark_inliers = [&](GroundReason r) {
          for (std::size_t k = 0; k < len; ++k)
            if (m.inlier[k]) reason[m.pi[k]] = r;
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
          const auto begin = static_cast<std::uint32_t>(m.candidate_points.size());
          for (std::size_t k = 0; k < len; ++k)
            if (m.inlier[k]) m.candidate_points.push_back(m.pi[k]);
          m.candidates.push_back({flatness, line_variable, begin, static_cast<std::uint32_t>(m.candidate_points.size())});
          mark_inliers(GroundReason::rejected_patch);  // until TGR reverts it
        }
      }

      // TGR: revert elevated but flat-enough near patches, relative to this ring's flatness statistics.
      if (!m.candidates.empty() && P.enable_tgr) {
        double mean = 0, stdev = 0;
        mean_std(m.ring_flatness, mean, stdev);
        const double mu = mean + 1.5 * stdev;
        for (const auto& c : m.candidates) {
          double p_flat = 1.0 / (1.0 + std::exp((c.flatness - mu) / (mu / 10)));
          if (c.end - c.begin > 1500 && c.flatness < P.th_dist * P.th_dist) p_flat = 1.0;
          const double p_line = c.line_variable > 8.0 ? 0.0 : 1.0;
          if (p_line * p_flat > 0.5)
            for (std::uint32_t k = c.begin; k < c.end; ++k) reason[m.candidate_points[k]] = GroundReason::ground;
        }
      }
    }
  }

  // 3. A-GLE: fold this frame's near-ring statistics into the thresholds for the next frame.
  for (int r = 0; r < P.num_rings_of_interest; ++r) {
    auto& eh = elevation_hist_[r];
    auto& fh = flatness_hist_[r];
    eh.insert(eh.end(), new_elev[r].begin(), new_elev[r].end());
    fh.insert(fh.end(), new_flat[r].begin(), new_flat[r].end());
  }
  update_thresholds();

  // 4. Optional RANSAC refinement (Waymo in the reference code), then the index lists.
  if (P.refine) ransac_refine_ground(cloud, out.sensor_height_used, P, reason);
  out.ground.clear();
  out.nonground.clear();
  for (std::size_t i = 0; i < n; ++i)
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
