#include "psa/trainer/ssl/moco_queue.hpp"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/core/grad_mode.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/zeros.h>

#include <algorithm>
#include <string>

#include "psa/common/error.hpp"
#include "tensor_checks.hpp"

namespace psa::trainer {

MoCoQueueImpl::MoCoQueueImpl(std::int64_t size, std::int64_t dim, std::uint64_t seed) : size_(size), dim_(dim) {
  if (size < 1) throw UsageError("MoCo queue size must be >= 1, got " + std::to_string(size));
  if (dim < 1) throw UsageError("MoCo queue dimension must be >= 1, got " + std::to_string(dim));
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(seed);
  at::Tensor initial = at::randn({size, dim}, generator, at::TensorOptions().dtype(at::kFloat));
  initial = initial / initial.norm(2, {1}, /*keepdim=*/true).clamp_min(1e-12);
  keys_ = register_buffer("keys", initial);
  pointer_ = register_buffer("pointer", at::zeros({1}, at::TensorOptions().dtype(at::kLong)));
}

std::int64_t MoCoQueueImpl::write_position() const { return pointer_.item<std::int64_t>(); }

void MoCoQueueImpl::enqueue(const at::Tensor& keys) {
  ssl_detail::require_matrix(keys, dim_, "MoCo queue keys");
  const std::int64_t n = keys.size(0);
  if (n == 0) return;
  at::NoGradGuard no_grad;
  // to(device) and torch::load swap the storage under the same tensor (set_data / set_), so the members stay
  // the registered buffers.
  at::Tensor& stored = keys_;
  at::Tensor& pointer = pointer_;
  const std::int64_t position = pointer.item<std::int64_t>();
  if (position < 0 || position >= size_)
    throw Error("MoCo queue write position " + std::to_string(position) + " is outside [0, " + std::to_string(size_) + ") (a corrupt checkpoint?)");
  const std::int64_t kept = std::min(n, size_);
  const at::Tensor rows = keys.detach().slice(0, n - kept, n).to(stored.options());
  // The kept rows land where sequential writing would have put them: after the n - kept overwritten ones.
  const std::int64_t start = (position + n - kept) % size_;
  const std::int64_t first = std::min(kept, size_ - start);
  stored.slice(0, start, start + first).copy_(rows.slice(0, 0, first));
  if (first < kept) stored.slice(0, 0, kept - first).copy_(rows.slice(0, first, kept));
  pointer.fill_((position + n) % size_);
}

}  // namespace psa::trainer
