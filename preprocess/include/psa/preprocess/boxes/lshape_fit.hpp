#pragma once
// Search-based rectangle fitting (Zhang et al., "Efficient L-shape fitting for vehicle detection using laser
// scanners", IV 2017): try every orientation on a grid over [0, 90] degrees, score the points' distances to
// the enclosing rectangle's edges with one of three criteria, keep the best orientation (ties: see
// LShapeTieBreak), and return the enclosing rectangle there with l >= w.
//
// Fast path (the default), which returns exactly what the exhaustive search returns:
//   - the rectangle edges at an angle come from the convex hull's vertices (the extreme points of any
//     direction are hull vertices), so each angle costs one pass over the points instead of two;
//   - closeness: best-first branch and bound over the angle grid. A block of angles around a centre angle
//     is skipped when an upper bound of the score inside the block is below the best score found; the bound
//     uses that a point's distance to an edge changes by at most (r_i + R) |dtheta| (r_i: the point's
//     radius about the cluster centre, R: the largest radius), with a margin for float rounding.
//   - area: the criterion depends on the extremes only, so it runs on the hull alone.
//   - variance: every grid angle (no bound), on the hull-derived edges.
// Degenerate clusters (all points on one line, or one point) have no L-shape: they get the segment itself
// (w = 0, heading along it) for every criterion.
#include <cstddef>
#include <memory>
#include <span>
#include <string>

#include "psa/preprocess/boxes/bev_rectangle.hpp"

namespace psa::preprocess {

enum class LShapeCriterion {
  area,       // minimise the rectangle area
  closeness,  // maximise sum 1 / max(d_i, d0), d_i = distance to the nearest edge (PSA-SSL, MODEST)
  variance,   // minimise the variances of the distances to the two edges each point is nearest to
};

// "area" / "closeness" / "variance"
std::string criterion_name(LShapeCriterion c);
// Inverse of criterion_name; throws psa::UsageError listing the valid names.
LShapeCriterion parse_criterion(const std::string& name);

// Which of several grid angles with the same best score wins. The closeness criterion saturates at d0, so
// small or thin clusters (every point within d0 of an edge over a range of angles) tie on a plateau; the
// reference keeps its first angle, which pulls headings toward 0 degrees by up to half the plateau.
enum class LShapeTieBreak {
  min_area,  // the smallest enclosing rectangle among the tied angles, then the lowest angle (default)
  first,     // the lowest angle (the reference code's strict '>')
};
std::string tie_break_name(LShapeTieBreak t);  // "min-area" / "first"
LShapeTieBreak parse_tie_break(const std::string& name);  // throws psa::UsageError listing the names

struct LShapeParams {
  LShapeCriterion criterion = LShapeCriterion::closeness;  // PSA-SSL reference fit_box, method 'closeness_to_edge'
  double angle_step_deg = 0.1;  // degrees between tried orientations (reference 0.1; PythonRobotics 1.0)
  double d0 = 0.01;             // m, smallest distance the closeness criterion counts (reference 0.01)
  LShapeTieBreak tie_break = LShapeTieBreak::min_area;  // see LShapeTieBreak (reference: first)
  bool exhaustive = false;      // true: score every grid angle with edges from all points (the literal
                                // reference algorithm, for tests); false: the fast path, same result

  void validate() const;  // psa::UsageError naming the offending value
};

struct LShapeResult {
  BevRectangle rect;          // canonical: l >= w, yaw in [0, pi)
  int angle_index = 0;        // chosen grid angle = angle_index * angle_step_deg; -1 for degenerate input
  double score = 0;           // criterion value there (higher is better)
  int evaluations = 0;        // grid angles scored (speed statistic)
  int ties = 0;               // grid angles that reached the best score (1 = no tie)
  bool degenerate = false;    // collinear or coincident points: the segment was returned
};

// Reusable fitter: holds the angle tables and scratch buffers, so one per thread avoids allocations.
class LShapeFitter {
 public:
  explicit LShapeFitter(const LShapeParams& params = {});
  ~LShapeFitter();
  LShapeFitter(LShapeFitter&&) noexcept;
  LShapeFitter& operator=(LShapeFitter&&) noexcept;
  LShapeFitter(const LShapeFitter&) = delete;
  LShapeFitter& operator=(const LShapeFitter&) = delete;

  const LShapeParams& params() const;
  // Number of grid angles: 0, step, 2 step, ... up to and including 90 degrees.
  int grid_size() const;

  // Fits the xy points (same length, all finite). Throws psa::Error for empty input or mismatched lengths
  // (message carries both sizes) and for a non-finite coordinate (naming the index).
  LShapeResult fit(std::span<const float> x, std::span<const float> y);

  // The criterion at grid angle `index` with edges from all points (the reference definition); for tests.
  double score_at(std::span<const float> x, std::span<const float> y, int index);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One-shot convenience wrapper.
LShapeResult fit_lshape(std::span<const float> x, std::span<const float> y, const LShapeParams& params = {});

}  // namespace psa::preprocess
