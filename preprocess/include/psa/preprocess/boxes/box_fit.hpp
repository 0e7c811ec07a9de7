#pragma once
// One upright 3-D box per cluster: a bird's-eye rectangle from the chosen method plus a z range.
//   lshape-closeness  L-shape search, closeness criterion (PSA-SSL reference and MODEST; the default)
//   lshape-area       L-shape search, area criterion
//   lshape-variance   L-shape search, variance criterion (Zhang et al.'s recommendation)
//   minarea           CGAL minimum-area enclosing rectangle
//   pca               principal-axis rectangle
// z range: "cluster" takes the cluster's own z extent (the reference: h = z_max - z_min, centre halfway);
// "ground" puts the bottom on the local ground below the cluster (never above the cluster's lowest point),
// for boxes that reach the road like annotated ones do.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "psa/common/box3d.hpp"
#include "psa/common/config.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/preprocess/boxes/bev_rectangle.hpp"
#include "psa/preprocess/boxes/lshape_fit.hpp"

namespace psa::preprocess {

enum class FitMethod { lshape_closeness, lshape_area, lshape_variance, minarea, pca };

std::string fit_method_name(FitMethod m);
// Throws psa::UsageError listing fit_method_names().
FitMethod parse_fit_method(const std::string& name);
std::vector<std::string> fit_method_names();

struct BoxFitParams {
  std::string method = "lshape-closeness";  // one of fit_method_names() (reference: closeness_to_edge)
  double angle_step_deg = 0.1;  // L-shape search step, degrees (reference 0.1)
  double d0 = 0.01;             // m, closeness criterion's distance floor (reference 0.01)
  std::string tie_break = "min-area";  // L-shape ties: "min-area" or "first" (reference); see LShapeTieBreak
  bool exhaustive = false;      // L-shape: score every grid angle the slow way (same result; for checks)
  std::string z_range = "cluster";  // "cluster" (z extent of the points, reference) or "ground" (bottom on the
                                    // local ground)

  void validate() const;  // psa::UsageError naming the offending value
  LShapeParams lshape() const;  // the L-shape parameters for this method (criterion from `method`)
};

config::Params bind_params(BoxFitParams& p);

// Fits boxes one cluster at a time, reusing its buffers (one per thread).
class BoxFitter {
 public:
  explicit BoxFitter(const BoxFitParams& params = {});

  const BoxFitParams& params() const { return params_; }
  FitMethod method() const { return method_; }

  // The bird's-eye rectangle of xy points (non-empty, finite).
  BevRectangle fit_rectangle(std::span<const float> x, std::span<const float> y);

  // The box of cloud points `indices` (non-empty, finite). `ground_z`: the local ground height, used by
  // z_range "ground" (without it the cluster's own extent is used).
  Box3D fit(const PointCloud& cloud, std::span<const std::uint32_t> indices,
            std::optional<double> ground_z = std::nullopt);

 private:
  BoxFitParams params_;
  FitMethod method_;
  bool bottom_on_ground_ = false;
  LShapeFitter lshape_;
  std::vector<float> x_, y_;
};

}  // namespace psa::preprocess
