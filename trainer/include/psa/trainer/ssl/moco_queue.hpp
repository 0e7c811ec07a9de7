#pragma once
// The MoCo negative queue: a ring buffer of K unit-length keys. Keys and the write position are registered
// buffers, so Module::to(device) moves them and torch::save / torch::load of any module holding the queue
// (the pretraining model) captures both: a resumed run continues with the same negatives.
#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <cstdint>

namespace psa::trainer {

class MoCoQueueImpl : public torch::nn::Module {
 public:
  // K = size rows of dimension dim, initialised with random unit vectors drawn from `seed` (independent of the
  // global torch generator, so the queue start is reproducible whatever else consumed random numbers). Throws
  // psa::UsageError for a size or dim < 1.
  MoCoQueueImpl(std::int64_t size, std::int64_t dim, std::uint64_t seed = 0);

  // Writes the rows of keys [n, dim] at the write position with wrap-around and advances it by n (mod K). The
  // result is exactly that of writing the rows one by one in order: a batch larger than K therefore leaves its
  // last K rows (the oldest n - K are overwritten within the same call). Rows are copied as given (callers pass
  // unit vectors); no gradient. n = 0 is a no-op.
  void enqueue(const at::Tensor& keys);

  const at::Tensor& keys() const { return keys_; }  // [K, dim] on the module's device
  std::int64_t write_position() const;               // next row to be written, in [0, K)
  std::int64_t size() const { return size_; }
  std::int64_t dim() const { return dim_; }

 private:
  std::int64_t size_, dim_;
  at::Tensor keys_;     // [K, dim] float32
  at::Tensor pointer_;  // [1] int64: the write position (a buffer so it is saved and loaded with the keys)
};
TORCH_MODULE(MoCoQueue);

}  // namespace psa::trainer
