#include "psa/preprocess/ground/ransac_refine.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

#include "psa/preprocess/ground/patchworkpp.hpp"

namespace psa::preprocess {
namespace {

struct PlaneZ {  // z = a x + b y + c
  double a = 0, b = 0, c = 0;
  double residual(double x, double y, double z) const { return std::abs(z - (a * x + b * y + c)); }
};

bool solve3(const double* x, const double* y, const double* z, PlaneZ& out) {
  Eigen::Matrix3d A;
  Eigen::Vector3d rhs;
  for (int k = 0; k < 3; ++k) {
    A.row(k) << x[k], y[k], 1.0;
    rhs(k) = z[k];
  }
  Eigen::FullPivLU<Eigen::Matrix3d> lu(A);
  if (!lu.isInvertible()) return false;
  const Eigen::Vector3d s = lu.solve(rhs);
  out = {s(0), s(1), s(2)};
  return true;
}

}  // namespace

std::size_t ransac_refine_ground(const PointCloud& cloud, double sensor_height, const PatchworkppParams& P,
                                 std::vector<GroundReason>& reason) {
  std::vector<std::uint32_t> cand;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (reason[i] == GroundReason::ground || reason[i] == GroundReason::nonfinite) continue;
    if (cloud.z[i] + sensor_height < P.refine_candidate_max_z && std::abs(cloud.x[i]) < P.refine_candidate_x &&
        std::abs(cloud.y[i]) < P.refine_candidate_y)
      cand.push_back(static_cast<std::uint32_t>(i));
  }
  if (cand.size() < static_cast<std::size_t>(std::max(P.refine_min_candidates, 3))) return 0;

  // Inlier threshold: median absolute deviation of z, as scikit-learn's RANSACRegressor defaults to.
  std::vector<double> zs(cand.size());
  for (std::size_t k = 0; k < cand.size(); ++k) zs[k] = cloud.z[cand[k]];
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double med = median(zs);
  for (double& z : zs) z = std::abs(z - med);
  const double thr = std::max(median(zs), 1e-6);

  std::mt19937_64 rng(P.refine_seed);
  PlaneZ best;
  std::size_t best_inliers = 0;
  for (int t = 0; t < P.refine_trials; ++t) {
    double x[3], y[3], z[3];
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t i = cand[rng() % cand.size()];
      x[k] = cloud.x[i], y[k] = cloud.y[i], z[k] = cloud.z[i];
    }
    PlaneZ p;
    if (!solve3(x, y, z, p)) continue;
    std::size_t inl = 0;
    for (std::uint32_t i : cand) inl += p.residual(cloud.x[i], cloud.y[i], cloud.z[i]) < thr;
    if (inl > best_inliers) best_inliers = inl, best = p;
  }
  if (best_inliers < 3) return 0;
  // Least-squares refit on the inliers of the best sample.
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (std::uint32_t i : cand) {
    if (best.residual(cloud.x[i], cloud.y[i], cloud.z[i]) >= thr) continue;
    const Eigen::Vector3d row(cloud.x[i], cloud.y[i], 1.0);
    AtA += row * row.transpose();
    Atb += row * double(cloud.z[i]);
  }
  const Eigen::Vector3d s = AtA.ldlt().solve(Atb);
  // Plane a x + b y - z + c = 0, normal scaled to unit length with +z up: signed distance above the plane.
  const double norm = std::sqrt(s(0) * s(0) + s(1) * s(1) + 1.0);
  std::size_t changed = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (reason[i] == GroundReason::ground || reason[i] == GroundReason::nonfinite) continue;
    if (!(std::abs(cloud.x[i]) < P.refine_apply_x && std::abs(cloud.y[i]) < P.refine_apply_y)) continue;
    const double signed_dist = (cloud.z[i] - (s(0) * cloud.x[i] + s(1) * cloud.y[i] + s(2))) / norm;
    if (signed_dist < P.refine_dist) {
      reason[i] = GroundReason::ground;
      ++changed;
    }
  }
  return changed;
}

}  // namespace psa::preprocess
