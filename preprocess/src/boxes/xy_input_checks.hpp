#pragma once
// Input checks shared by the rectangle fitters (private to src/boxes).
#include <cmath>
#include <span>
#include <string>

#include "psa/common/error.hpp"

namespace psa::preprocess::detail {

// Throws psa::Error "<what>: x has N entries, y has M", "<what>: no points" or "<what>: point i has a
// non-finite coordinate".
inline void check_xy(std::span<const float> x, std::span<const float> y, const std::string& what) {
  if (x.size() != y.size())
    throw Error(what + ": x has " + std::to_string(x.size()) + " entries, y has " + std::to_string(y.size()));
  if (x.empty()) throw Error(what + ": no points");
  for (std::size_t i = 0; i < x.size(); ++i)
    if (!std::isfinite(x[i]) || !std::isfinite(y[i]))
      throw Error(what + ": point " + std::to_string(i) + " has a non-finite coordinate");
}

}  // namespace psa::preprocess::detail
