#include "psa/trainer/pooling.hpp"

#include <ATen/Dispatch.h>
#include <ATen/Parallel.h>
#include <ATen/ops/full.h>
#include <ATen/ops/nonzero.h>
#include <ATen/ops/zeros.h>
#include <torch/csrc/autograd/custom_function.h>

#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

// Channels are split over threads: every thread walks all rows for its channel range, so no two threads touch
// the same output element and the row order decides ties.
template <typename T>
void segment_max_cpu(const at::Tensor& x, const std::int64_t* ids, at::Tensor& out, at::Tensor& winner) {
  const std::int64_t rows = x.size(0), channels = x.size(1);
  const T* xp = x.data_ptr<T>();
  T* op = out.data_ptr<T>();
  std::int64_t* wp = winner.data_ptr<std::int64_t>();
  at::parallel_for(0, channels, 16, [&](std::int64_t c0, std::int64_t c1) {
    for (std::int64_t r = 0; r < rows; ++r) {
      const std::int64_t s = ids[r];
      if (s < 0) continue;
      const T* row = xp + r * channels;
      T* best = op + s * channels;
      std::int64_t* who = wp + s * channels;
      for (std::int64_t c = c0; c < c1; ++c)
        if (who[c] < 0 || row[c] > best[c]) {
          best[c] = row[c];
          who[c] = r;
        }
    }
  });
}

class SegmentMaxPool : public torch::autograd::Function<SegmentMaxPool> {
 public:
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& x, const at::Tensor& ids, std::int64_t segments) {
    const std::int64_t channels = x.size(1);
    at::Tensor out = at::zeros({segments, channels}, x.options());
    at::Tensor winner = at::full({segments, channels}, -1, x.options().dtype(at::kLong));
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "segment_max_pool", [&] { segment_max_cpu<scalar_t>(x, ids.data_ptr<std::int64_t>(), out, winner); });
    ctx->save_for_backward({winner});
    ctx->saved_data["rows"] = x.size(0);
    return out;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::variable_list grads) {
    const at::Tensor winner = ctx->get_saved_variables()[0];
    const at::Tensor grad_out = grads[0].contiguous();
    const std::int64_t rows = ctx->saved_data["rows"].toInt(), segments = winner.size(0), channels = winner.size(1);
    at::Tensor grad_x = at::zeros({rows, channels}, grad_out.options());
    AT_DISPATCH_FLOATING_TYPES(grad_out.scalar_type(), "segment_max_pool_backward", [&] {
      const std::int64_t* wp = winner.data_ptr<std::int64_t>();
      const scalar_t* gp = grad_out.data_ptr<scalar_t>();
      scalar_t* xp = grad_x.data_ptr<scalar_t>();
      // Each row belongs to one segment, so (winner, channel) targets are distinct across segments.
      at::parallel_for(0, segments, 64, [&](std::int64_t s0, std::int64_t s1) {
        for (std::int64_t s = s0; s < s1; ++s)
          for (std::int64_t c = 0; c < channels; ++c)
            if (const std::int64_t r = wp[s * channels + c]; r >= 0) xp[r * channels + c] = gp[s * channels + c];
      });
    });
    return {grad_x, at::Tensor(), at::Tensor()};
  }
};

}  // namespace

at::Tensor segment_max_pool(const at::Tensor& features, const at::Tensor& segment_ids, std::int64_t segments, ComputeBackend backend) {
  if (!features.defined() || features.dim() != 2) throw Error("segment_max_pool needs [rows, C] features");
  if (!segment_ids.defined() || segment_ids.dim() != 1 || !at::isIntegralType(segment_ids.scalar_type(), false))
    throw Error("segment ids must be a 1-D integer tensor");
  if (segment_ids.size(0) != features.size(0))
    throw Error("segment ids have " + std::to_string(segment_ids.size(0)) + " entries, features have " + std::to_string(features.size(0)) + " rows");
  if (segments < 0) throw Error("segment count " + std::to_string(segments) + " is negative");
  if (segment_ids.device() != features.device())
    throw Error("segment ids on " + segment_ids.device().str() + ", features on " + features.device().str());
  if (!at::isFloatingType(features.scalar_type())) throw Error("segment_max_pool needs floating-point features");
  const at::Tensor ids = segment_ids.to(at::kLong).contiguous();
  if (ids.numel() > 0) {
    const std::int64_t top = ids.max().item<std::int64_t>();
    if (top >= segments) throw Error("segment id " + std::to_string(top) + " is out of range for " + std::to_string(segments) + " segments");
  }
  const bool cpu = backend == ComputeBackend::cpu_kernels || (backend == ComputeBackend::automatic && features.device().is_cpu());
  if (cpu) {
    if (!features.device().is_cpu()) throw Error("the CPU pooling kernel got tensors on " + features.device().str());
    return SegmentMaxPool::apply(features.contiguous(), ids, segments);
  }
  // Device-agnostic path: scatter_reduce("amax") and its builtin gradient (which splits ties evenly).
  const at::Tensor keep = at::nonzero(ids.ge(0)).squeeze(1);
  const at::Tensor rows = features.index_select(0, keep);
  const at::Tensor kept_ids = ids.index_select(0, keep);
  return at::zeros({segments, features.size(1)}, features.options())
      .scatter_reduce(0, kept_ids.unsqueeze(1).expand({kept_ids.size(0), features.size(1)}), rows, "amax", /*include_self=*/false);
}

at::Tensor global_max_pool(const SparseTensor& x) {
  if (!x.defined()) throw Error("global_max_pool on an undefined sparse tensor");
  const at::Tensor batch = x.coordinates().select(1, 0);
  return segment_max_pool(x.features(), batch, x.batch_size(), x.manager()->options().backend);
}

}  // namespace psa::trainer
