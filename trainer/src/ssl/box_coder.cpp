#include "psa/trainer/ssl/box_coder.hpp"

#include <ATen/ops/atan2.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/tensor.h>

#include <cmath>
#include <string>

#include "psa/common/error.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

namespace {

using ssl_detail::require_matrix;
using ssl_detail::require_same_rows;

void check_positive(double value, const char* field) {
  if (!(value > 0.0) || !std::isfinite(value)) throw UsageError(std::string("box coder ") + field + " must be positive and finite, got " + std::to_string(value));
}

}  // namespace

void BoxCoderParams::validate() const {
  check_positive(anchor_length, "anchor_length");
  check_positive(anchor_width, "anchor_width");
  check_positive(anchor_height, "anchor_height");
  check_positive(min_size, "min_size");
}

at::Tensor encode_box_targets(const at::Tensor& anchor_xyz, const at::Tensor& boxes, const BoxCoderParams& params) {
  params.validate();
  require_matrix(anchor_xyz, 3, "box coder anchors");
  require_matrix(boxes, 7, "box coder boxes");
  require_same_rows(anchor_xyz, "box coder anchors", boxes, "boxes");
  const at::Tensor a = anchor_xyz.to(boxes.options());
  const double diagonal = std::sqrt(params.anchor_length * params.anchor_length + params.anchor_width * params.anchor_width);
  const at::Tensor xy = (boxes.slice(1, 0, 2) - a.slice(1, 0, 2)) / diagonal;
  const at::Tensor z = (boxes.slice(1, 2, 3) - a.slice(1, 2, 3)) / params.anchor_height;
  at::Tensor sizes = boxes.slice(1, 3, 6).clamp_min(params.min_size).log();
  const at::Tensor anchor_log = at::tensor({std::log(params.anchor_length), std::log(params.anchor_width), std::log(params.anchor_height)}, boxes.options());
  sizes = sizes - anchor_log;
  const at::Tensor heading = boxes.slice(1, 6, 7);
  return at::cat({xy, z, sizes, heading.cos(), heading.sin()}, 1);
}

at::Tensor decode_box_targets(const at::Tensor& anchor_xyz, const at::Tensor& codes, const BoxCoderParams& params) {
  params.validate();
  require_matrix(anchor_xyz, 3, "box coder anchors");
  require_matrix(codes, kBoxCodeSize, "box coder codes");
  require_same_rows(anchor_xyz, "box coder anchors", codes, "codes");
  const at::Tensor a = anchor_xyz.to(codes.options());
  const double diagonal = std::sqrt(params.anchor_length * params.anchor_length + params.anchor_width * params.anchor_width);
  const at::Tensor xy = codes.slice(1, 0, 2) * diagonal + a.slice(1, 0, 2);
  const at::Tensor z = codes.slice(1, 2, 3) * params.anchor_height + a.slice(1, 2, 3);
  const at::Tensor anchor_size = at::tensor({params.anchor_length, params.anchor_width, params.anchor_height}, codes.options());
  const at::Tensor sizes = codes.slice(1, 3, 6).exp() * anchor_size;
  const at::Tensor heading = at::atan2(codes.slice(1, 7, 8), codes.slice(1, 6, 7));
  return at::cat({xy, z, sizes, heading}, 1);
}

}  // namespace psa::trainer
