#include "psa/trainer/sparse_features.hpp"

#include <ATen/ops/batch_norm.h>
#include <ATen/ops/mul.h>
#include <ATen/ops/add.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/relu.h>

#include <string>

#include "psa/common/error.hpp"
#include "psa/trainer/distributed/sync_batch_norm.hpp"
#include "psa/trainer/hashed_dropout.hpp"

namespace psa::trainer {

namespace {

void check_same_sites(const SparseTensor& a, const SparseTensor& b, const char* op) {
  if (!a.defined() || !b.defined()) throw Error(std::string(op) + " on an undefined sparse tensor");
  if (!a.same_sites(b))
    throw Error(std::string(op) + " needs tensors on the same voxels: got stride " + std::to_string(a.stride()) + " with " + std::to_string(a.rows()) +
                " rows and stride " + std::to_string(b.stride()) + " with " + std::to_string(b.rows()) +
                (a.manager() == b.manager() ? " rows" : " rows from different coordinate managers"));
}

}  // namespace

SparseTensor relu(const SparseTensor& x) { return x.with_features(at::relu(x.features())); }

SparseTensor dropout(const SparseTensor& x, double p, bool training) {
  return x.with_features(hashed_dropout(x.features(), p, training));
}

at::Tensor batch_norm_rows(const at::Tensor& features, const BatchNormState& state) {
  // World size 1 keeps torch's kernel, so single-process numbers stay bit-identical with or without sync.
  const bool synchronised = state.training && state.sync != nullptr && state.sync->world_size() > 1;
  if (features.size(0) == 0 && !synchronised) return features;
  const std::int64_t c = features.size(1);
  for (const at::Tensor* t : {&state.weight, &state.bias, &state.running_mean, &state.running_var})
    if (t->defined() && t->numel() != c)
      throw Error("batch norm parameter has " + std::to_string(t->numel()) + " entries, the features have " + std::to_string(c) + " channels");
  if (synchronised) return sync_batch_norm(features, state, *state.sync);
  if (state.training && features.size(0) == 1) {
    // One row (a tiny scene's deepest level): its unbiased variance is 0/0, which would write NaN into the running
    // variance and poison every later evaluation. The row is its own mean, so the output is beta exactly (torch's
    // kernel leaves rounding noise of ~1e-5 there) with zero gradient to the row and to gamma; the running
    // statistics are left as they are.
    at::Tensor out = features * 0.0;
    return state.bias.defined() ? out + state.bias : out;
  }
  return at::batch_norm(features, state.weight, state.bias, state.running_mean, state.running_var, state.training, state.momentum, state.eps,
                        /*cudnn_enabled=*/true);
}

SparseTensor batch_norm(const SparseTensor& x, const BatchNormState& state) {
  if (!x.defined()) throw Error("batch norm on an undefined sparse tensor");
  return x.with_features(batch_norm_rows(x.features(), state));
}

SparseTensor cat_features(const std::vector<SparseTensor>& parts) {
  if (parts.empty()) throw Error("cat_features of no tensors");
  std::vector<at::Tensor> features;
  for (const SparseTensor& p : parts) {
    check_same_sites(parts.front(), p, "cat_features");
    features.push_back(p.features());
  }
  return parts.front().with_features(at::cat(features, 1));
}

SparseTensor add_features(const SparseTensor& a, const SparseTensor& b) {
  check_same_sites(a, b, "add_features");
  if (a.channels() != b.channels())
    throw Error("add_features: " + std::to_string(a.channels()) + " channels against " + std::to_string(b.channels()));
  return a.with_features(a.features().add(b.features()));
}

}  // namespace psa::trainer
