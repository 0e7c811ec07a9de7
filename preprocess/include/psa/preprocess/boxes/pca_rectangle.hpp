#pragma once
// PCA box ("pca"): the rectangle aligned with the principal axis of the cluster's xy covariance, enclosing
// every point. Cheap and smooth, but biased for L-shaped views of vehicles, whose principal axis runs
// diagonally between the two visible sides.
#include <span>

#include "psa/preprocess/boxes/bev_rectangle.hpp"

namespace psa::preprocess {

// Canonical rectangle (l >= w, yaw in [0, pi)). An isotropic point set (no principal axis) gets yaw 0.
// Throws psa::Error for empty input, mismatched lengths or a non-finite coordinate.
BevRectangle fit_pca_rectangle(std::span<const float> x, std::span<const float> y);

}  // namespace psa::preprocess
