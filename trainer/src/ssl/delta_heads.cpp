#include "psa/trainer/ssl/delta_heads.hpp"

#include <ATen/ops/cat.h>
#include <ATen/ops/relu.h>
#include <ATen/ops/stack.h>
#include <torch/nn/modules/linear.h>

#include <string>

#include "psa/common/error.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

void DeltaHeadsConfig::validate() const {
  if (embedding < 1) throw UsageError("delta heads embedding must be >= 1, got " + std::to_string(embedding));
  if (hidden < 1) throw UsageError("delta heads hidden must be >= 1, got " + std::to_string(hidden));
}

DeltaHeadsImpl::DeltaHeadsImpl(DeltaHeadsConfig config) : config_(config) {
  config_.validate();
  const int in = 2 * config_.embedding, h = config_.hidden;
  rotation1_ = register_module("rotation1", torch::nn::Linear(in, h));
  rotation2_ = register_module("rotation2", torch::nn::Linear(h, h));
  rotation_out_ = register_module("rotation_out", torch::nn::Linear(h, 2));
  scale1_ = register_module("scale1", torch::nn::Linear(in, h));
  scale2_ = register_module("scale2", torch::nn::Linear(h, h));
  scale_out_ = register_module("scale_out", torch::nn::Linear(h, 1));
}

at::Tensor DeltaHeadsImpl::forward(const at::Tensor& query, const at::Tensor& key) {
  ssl_detail::require_matrix(query, config_.embedding, "delta heads query embeddings");
  ssl_detail::require_matrix(key, config_.embedding, "delta heads key embeddings");
  ssl_detail::require_same_rows(query, "delta heads query embeddings", key, "key embeddings");
  const at::Tensor pair = at::cat({query, key.to(query.options())}, 1);
  const at::Tensor rotation = rotation_out_->forward(at::relu(rotation2_->forward(at::relu(rotation1_->forward(pair)))));
  const at::Tensor scale = scale_out_->forward(at::relu(scale2_->forward(at::relu(scale1_->forward(pair)))));
  return at::cat({rotation, scale}, 1);
}

at::Tensor delta_targets(const at::Tensor& query_boxes, const at::Tensor& key_boxes) {
  ssl_detail::require_matrix(query_boxes, 7, "delta query boxes");
  ssl_detail::require_matrix(key_boxes, 7, "delta key boxes");
  ssl_detail::require_same_rows(query_boxes, "delta query boxes", key_boxes, "key boxes");
  const at::Tensor dh = query_boxes.select(1, 6) - key_boxes.select(1, 6);
  const at::Tensor ratio = query_boxes.select(1, 3) / key_boxes.select(1, 3).clamp_min(1e-5);
  return at::stack({dh.cos(), dh.sin(), ratio}, 1);
}

}  // namespace psa::trainer
