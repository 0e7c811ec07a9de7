#include "psa/preprocess/boxes/box_fit.hpp"

#include <algorithm>

#include "psa/common/error.hpp"
#include "psa/preprocess/boxes/min_area_rectangle.hpp"
#include "psa/preprocess/boxes/pca_rectangle.hpp"

namespace psa::preprocess {

std::string fit_method_name(FitMethod m) {
  switch (m) {
    case FitMethod::lshape_closeness: return "lshape-closeness";
    case FitMethod::lshape_area: return "lshape-area";
    case FitMethod::lshape_variance: return "lshape-variance";
    case FitMethod::minarea: return "minarea";
    case FitMethod::pca: return "pca";
  }
  return "?";
}

std::vector<std::string> fit_method_names() {
  return {"lshape-closeness", "lshape-area", "lshape-variance", "minarea", "pca"};
}

FitMethod parse_fit_method(const std::string& name) {
  for (FitMethod m : {FitMethod::lshape_closeness, FitMethod::lshape_area, FitMethod::lshape_variance,
                      FitMethod::minarea, FitMethod::pca})
    if (fit_method_name(m) == name) return m;
  throw UsageError("unknown box fit method '" + name +
                   "' (valid: lshape-closeness, lshape-area, lshape-variance, minarea, pca)");
}

LShapeParams BoxFitParams::lshape() const {
  LShapeParams p;
  p.angle_step_deg = angle_step_deg;
  p.d0 = d0;
  p.exhaustive = exhaustive;
  p.tie_break = parse_tie_break(tie_break);
  switch (parse_fit_method(method)) {
    case FitMethod::lshape_area: p.criterion = LShapeCriterion::area; break;
    case FitMethod::lshape_variance: p.criterion = LShapeCriterion::variance; break;
    default: p.criterion = LShapeCriterion::closeness; break;
  }
  return p;
}

void BoxFitParams::validate() const {
  parse_fit_method(method);
  lshape().validate();
  if (z_range != "cluster" && z_range != "ground")
    throw UsageError("unknown box z_range '" + z_range + "' (valid: cluster, ground)");
}

config::Params bind_params(BoxFitParams& p) {
  config::Params b;
  b.add_choice("method", &p.method, fit_method_names(), "box fitting method")
      .add("angle_step_deg", &p.angle_step_deg, "degrees between L-shape search angles")
      .add("d0", &p.d0, "m, closeness criterion distance floor")
      .add_choice("tie_break", &p.tie_break, {"min-area", "first"}, "L-shape ties: smallest rectangle or first angle")
      .add("exhaustive", &p.exhaustive, "L-shape: score every angle the slow way (same result)")
      .add_choice("z_range", &p.z_range, {"cluster", "ground"}, "box bottom: cluster extent or local ground");
  return b;
}

namespace {
LShapeParams validated_lshape(const BoxFitParams& p) {
  p.validate();
  return p.lshape();
}
}  // namespace

BoxFitter::BoxFitter(const BoxFitParams& params)
    : params_(params), method_(parse_fit_method(params.method)), lshape_(validated_lshape(params)) {
  bottom_on_ground_ = params_.z_range == "ground";
}

BevRectangle BoxFitter::fit_rectangle(std::span<const float> x, std::span<const float> y) {
  switch (method_) {
    case FitMethod::minarea: return fit_min_area_rectangle(x, y);
    case FitMethod::pca: return fit_pca_rectangle(x, y);
    default: return lshape_.fit(x, y).rect;
  }
}

Box3D BoxFitter::fit(const PointCloud& cloud, std::span<const std::uint32_t> indices, std::optional<double> ground_z) {
  if (indices.empty()) throw Error("box fit: cluster has no points");
  x_.resize(indices.size());
  y_.resize(indices.size());
  float zmin = cloud.z[indices[0]], zmax = zmin;
  for (std::size_t k = 0; k < indices.size(); ++k) {
    const std::uint32_t i = indices[k];
    if (i >= cloud.size())
      throw Error("box fit: point index " + std::to_string(i) + " outside the cloud of " +
                  std::to_string(cloud.size()) + " points");
    x_[k] = cloud.x[i];
    y_[k] = cloud.y[i];
    zmin = std::min(zmin, cloud.z[i]);
    zmax = std::max(zmax, cloud.z[i]);
  }
  const BevRectangle r = fit_rectangle(x_, y_);
  double bottom = zmin;
  if (bottom_on_ground_ && ground_z) bottom = std::min<double>(*ground_z, zmin);
  return to_box3d(r, bottom, zmax);
}

}  // namespace psa::preprocess
