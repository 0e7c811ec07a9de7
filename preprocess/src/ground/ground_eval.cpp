#include "psa/preprocess/ground/ground_eval.hpp"

#include <algorithm>

#include "psa/common/point_cloud.hpp"

namespace psa::preprocess {
namespace {
void count(BinaryScore& s, bool est, bool gt) {
  if (est && gt) ++s.tp;
  else if (est) ++s.fp;
  else if (gt) ++s.fn;
  else ++s.tn;
}
}  // namespace

double BinaryScore::precision() const { return tp + fp ? double(tp) / double(tp + fp) : 0.0; }
double BinaryScore::recall() const { return tp + fn ? double(tp) / double(tp + fn) : 0.0; }
double BinaryScore::f1() const {
  const double p = precision(), r = recall();
  return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
}
BinaryScore& BinaryScore::operator+=(const BinaryScore& o) {
  tp += o.tp, fp += o.fp, fn += o.fn, tn += o.tn;
  return *this;
}
GroundScores& GroundScores::operator+=(const GroundScores& o) {
  strict += o.strict;
  patchwork += o.patchwork;
  return *this;
}

GroundScores score_ground(const std::vector<std::uint8_t>& est, const std::vector<std::uint32_t>& labels,
                          const std::vector<float>& z, const GroundEvalParams& P) {
  check_per_point_size(labels.size(), est.size(), "labels");
  check_per_point_size(z.size(), est.size(), "z");
  // Classes are small integers: a lookup table keeps the per-point loop branch-light.
  std::vector<std::uint8_t> is_ground_class(1 << 16, 0), is_excluded(1 << 16, 0);
  for (auto c : P.ground_classes) is_ground_class[c] = 1;
  for (auto c : P.excluded_classes) is_excluded[c] = 1;
  GroundScores s;
  for (std::size_t i = 0; i < est.size(); ++i) {
    const std::uint16_t sem = static_cast<std::uint16_t>(labels[i] & 0xFFFFu);
    const bool e = est[i] != 0;
    const bool gt = is_ground_class[sem];
    count(s.strict, e, gt);
    if (is_excluded[sem]) continue;
    const bool gt_pw = gt || (sem == P.vegetation_class && z[i] < P.vegetation_max_z);
    count(s.patchwork, e, gt_pw);
  }
  return s;
}

double mask_agreement(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  check_per_point_size(b.size(), a.size(), "second mask");
  if (a.empty()) return 1.0;
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.size(); ++i) same += (a[i] != 0) == (b[i] != 0);
  return double(same) / double(a.size());
}

}  // namespace psa::preprocess
