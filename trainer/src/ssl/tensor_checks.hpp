#pragma once
// Private helpers of the ssl sources: shape strings and precondition checks whose messages carry the numbers.
#include <ATen/core/Tensor.h>
#include <ATen/TensorOperators.h>
#include <c10/util/StringUtil.h>

#include <cstdint>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer::ssl_detail {

inline std::string shape_of(const at::Tensor& t) { return t.defined() ? c10::str(t.sizes()) : std::string("undefined"); }

// Throws psa::Error unless `t` is a 2-D floating tensor with `columns` columns (any column count if < 0).
inline void require_matrix(const at::Tensor& t, std::int64_t columns, const std::string& what) {
  if (!t.defined() || t.dim() != 2 || (columns >= 0 && t.size(1) != columns))
    throw Error(what + " must be [N, " + (columns >= 0 ? std::to_string(columns) : std::string("C")) + "], got " + shape_of(t));
  if (!at::isFloatingType(t.scalar_type())) throw Error(what + " must be floating point, got " + std::string(c10::toString(t.scalar_type())));
}

inline void require_same_rows(const at::Tensor& a, const std::string& a_name, const at::Tensor& b, const std::string& b_name) {
  if (a.size(0) != b.size(0))
    throw Error(a_name + " has " + std::to_string(a.size(0)) + " rows, " + b_name + " has " + std::to_string(b.size(0)));
}

}  // namespace psa::trainer::ssl_detail
