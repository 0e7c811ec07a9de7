#include "psa/trainer/seg/linear_probe.hpp"

#include <ATen/core/grad_mode.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <utility>

#include "psa/augment/random.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer::seg {

ProbeNorm parse_probe_norm(const std::string& name) {
  if (name == "frame") return ProbeNorm::frame;
  if (name == "stored") return ProbeNorm::stored;
  throw UsageError("probe batch-norm mode must be 'frame' or 'stored', got '" + name + "'");
}

std::string to_string(ProbeNorm norm) { return norm == ProbeNorm::frame ? "frame" : "stored"; }

void LinearProbeParams::validate() const {
  if (epochs < 1) throw UsageError("probe epochs must be >= 1, got " + std::to_string(epochs));
  if (batch_size < 1) throw UsageError("probe batch_size must be >= 1, got " + std::to_string(batch_size));
  if (!(lr > 0) || !std::isfinite(lr)) throw UsageError("probe lr must be a finite number > 0, got " + std::to_string(lr));
  if (!(weight_decay >= 0) || !std::isfinite(weight_decay))
    throw UsageError("probe weight_decay must be a finite number >= 0, got " + std::to_string(weight_decay));
  if (max_voxels_per_frame < 0)
    throw UsageError("probe max_voxels_per_frame must be >= 0, got " + std::to_string(max_voxels_per_frame));
}

at::Tensor backbone_features(MinkUNetImpl& backbone, const SegSample& sample, const c10::Device& device, ProbeNorm norm) {
  if (sample.voxels.voxels() == 0) return at::zeros({0, backbone.output_channels()}, at::kFloat);
  at::NoGradGuard no_grad;
  const bool was_training = backbone.is_training();
  // Batch norm in training mode also moves the running statistics; the probe must leave the backbone as it found
  // it, so they are saved and put back.
  std::vector<at::Tensor> buffers = backbone.buffers(), saved;
  if (norm == ProbeNorm::frame)
    for (const at::Tensor& b : buffers) saved.push_back(b.clone());
  backbone.train(norm == ProbeNorm::frame);
  at::Tensor out;
  try {
    const VoxelBatch batch = make_voxel_batch({&sample.voxels}, at::TensorOptions().dtype(at::kFloat).device(device));
    out = backbone.forward(batch.tensor).features().to(at::kCPU, at::kFloat).contiguous();
  } catch (...) {
    backbone.train(was_training);
    throw;
  }
  for (std::size_t i = 0; i < saved.size(); ++i) buffers[i].copy_(saved[i]);
  backbone.train(was_training);
  return out;
}

std::vector<std::int64_t> sample_rows(std::int64_t rows, std::int64_t max_rows, std::uint64_t seed) {
  std::vector<std::int64_t> index(static_cast<std::size_t>(std::max<std::int64_t>(rows, 0)));
  for (std::size_t i = 0; i < index.size(); ++i) index[i] = static_cast<std::int64_t>(i);
  if (max_rows <= 0 || max_rows >= rows) return index;
  augment::Rng rng(seed);
  const std::size_t m = static_cast<std::size_t>(max_rows);
  for (std::size_t i = 0; i < m; ++i) std::swap(index[i], index[i + rng.below(index.size() - i)]);
  index.resize(m);
  std::sort(index.begin(), index.end());
  return index;
}

namespace {

// Logits with the ignore class pushed to -inf, so it is neither learned nor predicted.
at::Tensor masked_logits(const at::Tensor& standardized, const at::Tensor& weight, const at::Tensor& bias, int ignore_index) {
  at::Tensor logits = at::linear(standardized, weight, bias);
  if (ignore_index >= 0 && ignore_index < logits.size(1)) {
    at::Tensor mask = at::zeros({logits.size(1)}, logits.options());
    mask[ignore_index] = -std::numeric_limits<float>::infinity();
    logits = logits + mask;
  }
  return logits;
}

}  // namespace

at::Tensor LinearProbe::logits(const at::Tensor& features) const {
  return masked_logits((features - mean) * inv_std, weight, bias, ignore_index);
}

at::Tensor LinearProbe::predict(const at::Tensor& features) const {
  at::NoGradGuard no_grad;
  return logits(features).argmax(1);
}

namespace {

void check_probe_inputs(const at::Tensor& features, const at::Tensor& labels, int num_classes, const LinearProbeParams& params) {
  params.validate();
  if (num_classes < 2) throw UsageError("the probe needs >= 2 classes (incl. ignore), got " + std::to_string(num_classes));
  if (features.dim() != 2) throw UsageError("probe features must be [rows, channels], got " + std::to_string(features.dim()) + " dimensions");
  if (labels.dim() != 1 || labels.size(0) != features.size(0))
    throw UsageError("probe labels have " + std::to_string(labels.numel()) + " entries, features have " +
                     std::to_string(features.size(0)) + " rows");
  if (features.size(0) > 0 && !at::isfinite(features).all().item<bool>())
    throw UsageError("probe features hold NaN or Inf values");
}

// 1 / sqrt(class frequency), scaled to average 1 over the present classes; none without class_balanced.
c10::optional<at::Tensor> probe_class_weights(const at::Tensor& y, int num_classes, const LinearProbeParams& params, const c10::Device& device) {
  if (!params.class_balanced) return c10::nullopt;
  const at::Tensor counts = at::bincount(y, {}, num_classes).to(at::kFloat);
  at::Tensor w = at::where(counts > 0, counts.rsqrt(), at::zeros_like(counts));
  w = w * (static_cast<double>((counts > 0).sum().item<std::int64_t>()) / w.sum().item<double>());
  return w.to(device);
}

}  // namespace

LinearProbe train_linear_probe(const at::Tensor& features, const at::Tensor& labels, int num_classes, int ignore_index,
                               const LinearProbeParams& params, LinearProbeReport* report) {
  check_probe_inputs(features, labels, num_classes, params);
  const auto start = std::chrono::steady_clock::now();
  at::Tensor y = labels.to(at::kLong);
  if (y.numel() > 0 && (y.min().item<std::int64_t>() < 0 || y.max().item<std::int64_t>() >= num_classes))
    throw UsageError("probe labels must lie in [0, " + std::to_string(num_classes) + "), got [" + std::to_string(y.min().item<std::int64_t>()) +
                     ", " + std::to_string(y.max().item<std::int64_t>()) + "]");
  const at::Tensor keep = (y != ignore_index).nonzero().squeeze(1);
  if (keep.numel() == 0) throw UsageError("no probe training row has a learnable label (all " + std::to_string(y.numel()) + " are ignored)");
  at::Tensor x = features.index_select(0, keep).to(at::kFloat);
  y = y.index_select(0, keep);
  const std::int64_t n = x.size(0), channels = x.size(1);

  LinearProbe probe;
  probe.ignore_index = ignore_index;
  probe.mean = x.mean(0);
  // A constant channel (dead ReLU) has zero spread; it carries nothing and is left unscaled.
  const at::Tensor stddev = x.std(0, /*unbiased=*/false);
  probe.inv_std = at::where(stddev > 1e-12, stddev.reciprocal(), at::ones_like(stddev));
  x = (x - probe.mean) * probe.inv_std;

  const c10::optional<at::Tensor> class_weight = probe_class_weights(y, num_classes, params, x.device());

  // Zero start: the problem is convex, so the optimum does not depend on the start, and the result only on the
  // seed's batch order.
  at::Tensor weight = at::zeros({num_classes, channels}, x.options()).requires_grad_(true);
  at::Tensor bias = at::zeros({num_classes}, x.options()).requires_grad_(true);
  // Adam, written out (beta 0.9 / 0.999, eps 1e-8) so the probe depends on nothing but tensor ops.
  const double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  at::Tensor m_w = at::zeros_like(weight), v_w = at::zeros_like(weight), m_b = at::zeros_like(bias), v_b = at::zeros_like(bias);
  std::int64_t t = 0;
  augment::Rng rng(augment::mix_seed(params.seed, 17));
  std::vector<std::int64_t> order(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = i;
  std::vector<double> epoch_loss;
  for (int epoch = 0; epoch < params.epochs; ++epoch) {
    for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
    const at::Tensor perm = at::from_blob(order.data(), {n}, at::kLong).to(x.device());
    double loss_sum = 0;
    for (std::int64_t begin = 0; begin < n; begin += params.batch_size) {
      const std::int64_t end = std::min(n, begin + params.batch_size);
      const at::Tensor rows = perm.slice(0, begin, end);
      const at::Tensor xb = x.index_select(0, rows), yb = y.index_select(0, rows);
      at::Tensor loss = at::cross_entropy_loss(masked_logits(xb, weight, bias, ignore_index), yb, class_weight);
      if (params.weight_decay > 0) loss = loss + 0.5 * params.weight_decay * weight.pow(2).sum();
      weight.mutable_grad() = at::Tensor();
      bias.mutable_grad() = at::Tensor();
      loss.backward();
      loss_sum += loss.item<double>() * static_cast<double>(end - begin);
      ++t;
      at::NoGradGuard no_grad;
      const double c1 = 1 - std::pow(beta1, static_cast<double>(t)), c2 = 1 - std::pow(beta2, static_cast<double>(t));
      for (auto [p, m, v] : {std::tuple{weight, m_w, v_w}, std::tuple{bias, m_b, v_b}}) {
        const at::Tensor g = p.grad();
        m.mul_(beta1).add_(g, 1 - beta1);
        v.mul_(beta2).addcmul_(g, g, 1 - beta2);
        p.sub_(params.lr * (m / c1) / ((v / c2).sqrt() + eps));
      }
    }
    epoch_loss.push_back(loss_sum / static_cast<double>(n));
  }
  probe.weight = weight.detach();
  probe.bias = bias.detach();
  if (report) {
    report->voxels = n;
    report->epoch_loss = std::move(epoch_loss);
    at::NoGradGuard no_grad;
    report->train_accuracy = masked_logits(x, probe.weight, probe.bias, ignore_index).argmax(1).eq(y).to(at::kDouble).mean().item<double>();
    report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return probe;
}

std::vector<std::uint16_t> probe_predict_points(const LinearProbe& probe, const at::Tensor& voxel_features, const SegSample& sample) {
  const std::size_t points = sample.point_label.size();
  if (sample.voxels.point_to_voxel.size() != points)
    throw Error("sample has " + std::to_string(points) + " labelled points but " + std::to_string(sample.voxels.point_to_voxel.size()) +
                    " point-to-voxel entries",
                {"", sample.frame_id});
  if (voxel_features.size(0) != sample.voxels.voxels())
    throw Error("probe got " + std::to_string(voxel_features.size(0)) + " feature rows for " + std::to_string(sample.voxels.voxels()) +
                    " voxels",
                {"", sample.frame_id});
  std::vector<std::uint16_t> out(points, static_cast<std::uint16_t>(std::max(probe.ignore_index, 0)));
  if (sample.voxels.voxels() == 0) return out;
  const at::Tensor cls = probe.predict(voxel_features).to(at::kCPU, at::kLong).contiguous();
  const std::int64_t* c = cls.data_ptr<std::int64_t>();
  for (std::size_t i = 0; i < points; ++i) {
    const std::int64_t v = sample.voxels.point_to_voxel[i];
    if (v >= 0) out[i] = static_cast<std::uint16_t>(c[v]);
  }
  return out;
}

}  // namespace psa::trainer::seg
