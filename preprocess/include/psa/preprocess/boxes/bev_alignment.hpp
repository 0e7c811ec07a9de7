#pragma once
// Bird's-eye registration of two scans of one object, for aligning a moving object's scans before their union
// (temporal_aggregation.hpp). Translation only: over the few frames of an aggregation window a car or cyclist
// turns by a few degrees, while the centroid of what a scan sees moves by up to half the object's length.
#include <Eigen/Core>

#include <memory>
#include <vector>

namespace psa::preprocess {

struct BevAlignmentParams {
  double cell = 0.1;                           // m: both point sets are reduced to the means of their cells first
  std::vector<double> gates = {1.0, 0.5, 0.25};  // m: match distance of each stage, coarse to fine
  int passes_per_gate = 5;                     // ICP passes per stage (a stage ends early once a pass moves < 0.1 mm)
  double min_matched_share = 1.0 / 3;          // of the moving cells matched in the last pass, else no refinement
  int min_matches = 5;                         // and at least this many
  double max_shift = 2.5;                      // m: a result further than this from the start is refused (a face
                                               // slid onto another; half a long car is the most a view moves the
                                               // centroid)
};

// The fixed side prepared once (its cells, their residual weights, a lookup grid per gate), for aligning many
// scans onto one reference.
class BevAligner {
 public:
  explicit BevAligner(const std::vector<Eigen::Vector2d>& fixed, const BevAlignmentParams& params = {});
  ~BevAligner();
  BevAligner(BevAligner&&) noexcept;
  BevAligner& operator=(BevAligner&&) noexcept;

  // See align_translation_2d.
  Eigen::Vector2d align(const std::vector<Eigen::Vector2d>& moving, const Eigen::Vector2d& initial) const;

 private:
  struct Prepared;
  std::unique_ptr<Prepared> prepared_;
};

// The translation d (x y, metres) that puts `moving` onto `fixed` (moving - d lies on fixed), starting from
// `initial`: ICP on the cells of both sets, each pass matching every moving cell to the nearest fixed cell within
// the stage's gate and solving for the step in least squares, point-to-line where the fixed cells around the match
// lie on a line (a face can slide along itself; point-to-point would hold the estimate to the face's sampling)
// and point-to-point elsewhere. `initial` comes back unchanged when the last
// pass matches too few cells (no overlap to register on), when the result lies more than max_shift from it, when
// either set is empty or when there are no gates. Deterministic, and independent of the points' order.
Eigen::Vector2d align_translation_2d(const std::vector<Eigen::Vector2d>& fixed, const std::vector<Eigen::Vector2d>& moving,
                                     const Eigen::Vector2d& initial, const BevAlignmentParams& params = {});

}  // namespace psa::preprocess
