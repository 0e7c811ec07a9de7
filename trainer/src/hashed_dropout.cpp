#include "psa/trainer/hashed_dropout.hpp"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Dispatch.h>
#include <ATen/Parallel.h>
#include <ATen/ops/dropout.h>
#include <ATen/ops/empty_like.h>
#include <ATen/ops/mul.h>
#include <ATen/ops/zeros_like.h>
#include <torch/csrc/autograd/custom_function.h>

#include <cstdint>
#include <mutex>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

// splitmix64's finaliser over (seed, index): independent-looking 64-bit values for consecutive indices.
inline std::uint64_t mix(std::uint64_t seed, std::uint64_t index) {
  std::uint64_t z = seed + (index + 1) * 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// out[i] = in[i] * scale where the hash keeps element i (its top 32 bits below `keep_below`), else 0.
template <typename T>
void masked_scale(const T* in, T* out, std::int64_t n, std::uint64_t seed, std::uint64_t keep_below, T scale) {
  at::parallel_for(0, n, 1 << 15, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) out[i] = (mix(seed, static_cast<std::uint64_t>(i)) >> 32) < keep_below ? in[i] * scale : T(0);
  });
}

at::Tensor apply_mask(const at::Tensor& x, std::uint64_t seed, double p) {
  const at::Tensor in = x.contiguous();
  at::Tensor out = at::empty_like(in);
  const auto keep_below = static_cast<std::uint64_t>((1.0 - p) * 4294967296.0);
  AT_DISPATCH_FLOATING_TYPES(in.scalar_type(), "hashed_dropout", [&] {
    masked_scale<scalar_t>(in.data_ptr<scalar_t>(), out.data_ptr<scalar_t>(), in.numel(), seed, keep_below, static_cast<scalar_t>(1.0 / (1.0 - p)));
  });
  return out;
}

class HashedDropoutFunction : public torch::autograd::Function<HashedDropoutFunction> {
 public:
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& x, double p, std::int64_t seed) {
    ctx->saved_data["p"] = p;
    ctx->saved_data["seed"] = seed;
    return apply_mask(x, static_cast<std::uint64_t>(seed), p);
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::variable_list grads) {
    const double p = ctx->saved_data["p"].toDouble();
    const auto seed = static_cast<std::uint64_t>(ctx->saved_data["seed"].toInt());
    return {apply_mask(grads[0], seed, p), at::Tensor(), at::Tensor()};
  }
};

std::int64_t draw_seed() {
  auto generator = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(generator.mutex());
  return static_cast<std::int64_t>(at::check_generator<at::CPUGeneratorImpl>(generator)->random64());
}

}  // namespace

at::Tensor hashed_dropout(const at::Tensor& x, double p, bool training) {
  if (!(p >= 0.0 && p <= 1.0)) throw UsageError("dropout probability must lie in [0, 1], got " + std::to_string(p));
  if (!training || p == 0.0) return x;
  if (p == 1.0) return x.mul(0.0);
  if (!x.device().is_cpu() || !at::isFloatingType(x.scalar_type())) return at::dropout(x, p, training);
  return HashedDropoutFunction::apply(x, p, draw_seed());
}

}  // namespace psa::trainer
