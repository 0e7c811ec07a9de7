#include "psa/trainer/ssl/pretrain_model.hpp"

#include <ATen/core/grad_mode.h>
#include <ATen/ops/bincount.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/full.h>
#include <ATen/ops/nonzero.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/zeros.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/trainer/ssl/box_coder.hpp"
#include "psa/trainer/ssl/ema.hpp"
#include "psa/trainer/ssl/losses.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer {

namespace {

std::int64_t total_voxels(const PretrainView& view) {
  std::int64_t n = 0;
  for (const Voxelization& v : view.scenes) n += v.voxels();
  return n;
}

// The frame holding voxel `row` of the view (rows run scene by scene), for error messages.
std::string frame_of_row(const PretrainBatch& batch, const PretrainView& view, std::int64_t row) {
  for (std::size_t s = 0; s < view.scenes.size(); ++s) {
    if (row < view.scenes[s].voxels()) return s < batch.frame_id.size() ? batch.frame_id[s] : "scene " + std::to_string(s);
    row -= view.scenes[s].voxels();
  }
  return {};
}

void check_view(const PretrainBatch& batch, const PretrainView& view, const std::string& name) {
  const std::string first_frame = batch.frame_id.empty() ? std::string() : batch.frame_id.front();
  const std::int64_t voxels = total_voxels(view);
  if (static_cast<std::int64_t>(view.voxel_segment.size()) != voxels)
    throw Error(name + " view: voxel_segment has " + std::to_string(view.voxel_segment.size()) + " entries, the scenes have " + std::to_string(voxels) + " voxels", {"", first_frame});
  if (static_cast<std::int64_t>(view.voxel_box.size()) != voxels * kBoxValues)
    throw Error(name + " view: voxel_box has " + std::to_string(view.voxel_box.size()) + " values, expected " + std::to_string(voxels * kBoxValues) + " (" + std::to_string(kBoxValues) + " per voxel)", {"", first_frame});
  if (static_cast<std::int64_t>(view.segment_box.size()) != batch.segment_count * kBoxValues)
    throw Error(name + " view: segment_box has " + std::to_string(view.segment_box.size()) + " values, expected " + std::to_string(batch.segment_count * kBoxValues) + " for " + std::to_string(batch.segment_count) + " segments", {"", first_frame});
  for (const Voxelization& v : view.scenes)
    if (static_cast<std::int64_t>(v.features.size()) != v.voxels() * Voxelization::kFeatureCount)
      throw Error(name + " view: a scene has " + std::to_string(v.features.size()) + " feature values for " + std::to_string(v.voxels()) + " voxels", {"", first_frame});
  for (std::int64_t r = 0; r < voxels; ++r) {
    const std::int64_t s = view.voxel_segment[static_cast<std::size_t>(r)];
    if (s < -1 || s >= batch.segment_count)
      throw Error(name + " view: voxel " + std::to_string(r) + " has segment " + std::to_string(s) + ", outside [-1, " + std::to_string(batch.segment_count) + ")", {"", frame_of_row(batch, view, r)});
    if (s < 0) continue;
    for (int c = 0; c < kBoxValues; ++c)
      if (!std::isfinite(view.voxel_box[static_cast<std::size_t>(r * kBoxValues + c)]))
        throw Error(name + " view: voxel " + std::to_string(r) + " of segment " + std::to_string(s) + " has a non-finite box value", {"", frame_of_row(batch, view, r)});
  }
}

void check_batch(const PretrainBatch& batch) {
  const std::string first_frame = batch.frame_id.empty() ? std::string() : batch.frame_id.front();
  if (batch.query.scenes.size() != batch.key.scenes.size())
    throw Error("pretraining batch has " + std::to_string(batch.query.scenes.size()) + " query scenes but " + std::to_string(batch.key.scenes.size()) + " key scenes", {"", first_frame});
  if (batch.segment_count < 0) throw Error("pretraining batch has a negative segment count " + std::to_string(batch.segment_count), {"", first_frame});
  check_view(batch, batch.query, "query");
  check_view(batch, batch.key, "key");
}

at::Tensor int64_tensor(const std::vector<std::int64_t>& values, const c10::Device& device) {
  return at::from_blob(const_cast<std::int64_t*>(values.data()), {static_cast<std::int64_t>(values.size())}, at::TensorOptions().dtype(at::kLong)).clone().to(device);
}

at::Tensor float_matrix(const std::vector<float>& values, std::int64_t columns, const c10::Device& device) {
  return at::from_blob(const_cast<float*>(values.data()), {static_cast<std::int64_t>(values.size()) / columns, columns}, at::TensorOptions().dtype(at::kFloat)).clone().to(device);
}

VoxelBatch to_sparse(const PretrainView& view, const at::TensorOptions& options) {
  std::vector<const Voxelization*> frames;
  for (const Voxelization& v : view.scenes) frames.push_back(&v);
  return make_voxel_batch(frames, options);
}

// Per-voxel scene index from the frame row ranges.
at::Tensor scene_of_rows(const VoxelBatch& batch, const c10::Device& device) {
  std::vector<std::int64_t> scene;
  for (std::size_t b = 0; b + 1 < batch.row_offsets.size(); ++b) scene.insert(scene.end(), static_cast<std::size_t>(batch.row_offsets[b + 1] - batch.row_offsets[b]), static_cast<std::int64_t>(b));
  return int64_tensor(scene, device);
}

// Groups with at least one row: bincount over the non-negative ids.
at::Tensor occupied_groups(const at::Tensor& ids, std::int64_t groups) {
  const at::Tensor kept = ids.index_select(0, at::nonzero(ids.ge(0)).squeeze(1));
  return at::bincount(kept, {}, groups).gt(0);
}

// One view on the model's device: its sparse input, the backbone's output rows and each row's segment.
struct ViewOnDevice {
  VoxelBatch input;
  at::Tensor features;
  at::Tensor segment;  // segment id per row, or -1
};

// The box regression of both views' foreground voxels (query rows first, then key rows, in both the head's input
// and the targets): the smooth-L1 sum and the number of rows. key_side holds the key view's features for the
// head (the key encoder's, or the query encoder's when the key view's regression has a gradient).
std::pair<at::Tensor, std::int64_t> box_regression_sum(BoxHead& head, const PretrainModelConfig& config,
                                                       const PretrainBatch& batch, const ViewOnDevice& query,
                                                       const ViewOnDevice& key, const at::Tensor& key_side,
                                                       const Collectives& collectives) {
  const c10::Device dev = query.segment.device();
  const at::Tensor query_foreground = at::nonzero(query.segment.ge(0)).squeeze(1);
  const at::Tensor key_foreground = at::nonzero(key.segment.ge(0)).squeeze(1);
  const at::Tensor foreground = at::cat({query_foreground, key_foreground.add(query.features.size(0))});
  at::Tensor prediction;
  if (config.box_head_foreground_only)
    prediction = head->forward(
        at::cat({query.features.index_select(0, query_foreground), key_side.index_select(0, key_foreground)}, 0),
        collectives);
  else
    prediction = head->forward(at::cat({query.features, key_side}, 0), collectives).index_select(0, foreground);
  const at::Tensor anchors =
      at::cat({query.input.tensor.features().slice(1, 0, 3), key.input.tensor.features().slice(1, 0, 3)}, 0)
          .index_select(0, foreground);
  const at::Tensor boxes = at::cat({float_matrix(batch.query.voxel_box, kBoxValues, dev),
                                    float_matrix(batch.key.voxel_box, kBoxValues, dev)},
                                   0)
                               .index_select(0, foreground);
  const double anchor = config.anchor_size;
  const at::Tensor targets = encode_box_targets(anchors, boxes, BoxCoderParams{anchor, anchor, anchor, 1e-5});
  return {smooth_l1(prediction, targets, config.smooth_l1_beta).sum(), foreground.size(0)};
}

// One rank's sums and counts of a step, before the reduction over ranks.
struct LocalStepSums {
  const InfoNceResult& nce;
  at::Tensor box_sum, delta_sum;
  std::int64_t foreground_rows = 0, query_rows = 0, key_rows = 0;
};

// One reduction for every count and (detached) sum, so that normalisers and log values are global; then the
// loss (for the gradient, from this rank's sums) and the logged figures (global means).
void reduce_and_normalise(const LocalStepSums& sums, const PretrainModelConfig& config, bool has_box, bool has_delta,
                          const Collectives& collectives, PretrainStepOutput& out) {
  const c10::Device dev = sums.box_sum.device();
  const auto entry = [](const at::Tensor& t) { return t.detach().to(at::kDouble).reshape({}); };
  std::vector<double> host_counts = {static_cast<double>(sums.nce.count), static_cast<double>(sums.foreground_rows),
                                     static_cast<double>(sums.query_rows), static_cast<double>(sums.key_rows)};
  const at::Tensor counts =
      at::from_blob(host_counts.data(), {4}, at::TensorOptions().dtype(at::kDouble)).clone().to(dev);
  const at::Tensor local =
      at::cat({counts, at::stack({entry(sums.nce.correct), entry(sums.nce.loss_sum), entry(sums.box_sum),
                                  entry(sums.delta_sum), entry(sums.nce.positive_cosine_sum),
                                  entry(sums.nce.negative_cosine_sum)})});
  const at::Tensor global = collectives.all_reduce_sum(local).cpu().contiguous();
  const double* g = global.data_ptr<double>();
  const double segments = g[0], foreground = g[1];
  const double world = collectives.world_size();

  out.loss = sums.nce.loss_sum * (config.contrastive_weight * world / std::max(segments, 1.0));
  if (has_box) out.loss = out.loss + sums.box_sum * (config.box_weight * world / std::max(foreground, 1.0));
  if (has_delta) out.loss = out.loss + sums.delta_sum * (config.delta_weight * world / std::max(segments, 1.0));

  out.segments = static_cast<std::int64_t>(segments);
  out.foreground_voxels = static_cast<std::int64_t>(foreground);
  out.query_voxels = static_cast<std::int64_t>(g[2]);
  out.key_voxels = static_cast<std::int64_t>(g[3]);
  out.accuracy = g[4] / std::max(segments, 1.0);
  out.loss_contrastive = g[5] / std::max(segments, 1.0);
  out.loss_box = g[6] / std::max(foreground, 1.0);
  out.loss_delta = g[7] / std::max(segments, 1.0);
  out.positive_cosine = g[8] / std::max(segments, 1.0);
  out.negative_cosine = g[9] / std::max(segments, 1.0);
  out.loss_total = config.contrastive_weight * out.loss_contrastive + (has_box ? config.box_weight * out.loss_box : 0.0) +
                   (has_delta ? config.delta_weight * out.loss_delta : 0.0);
  out.contrastive_skipped = segments < 1.0;
}

}  // namespace

PretrainModelImpl::PretrainModelImpl(PretrainModelConfig config) : config_(std::move(config)) {
  config_.validate();
  if (config_.delta_heads && config_.pooling != ContrastPooling::cluster)
    throw UsageError("pretrain model delta_heads needs cluster pooling (its targets are per-segment boxes), got " + to_string(config_.pooling) + " pooling");
  query_backbone_ = register_module("query_backbone", MinkUNet(config_.backbone));
  key_backbone_ = register_module("key_backbone", MinkUNet(config_.backbone));
  const ProjectionHeadConfig projection{static_cast<int>(query_backbone_->output_channels()), config_.projection_hidden, config_.embedding, config_.dropout};
  query_projection_ = register_module("query_projection", ProjectionHead(projection));
  key_projection_ = register_module("key_projection", ProjectionHead(projection));
  copy_module_state(*key_backbone_, *query_backbone_);
  copy_module_state(*key_projection_, *query_projection_);
  if (config_.box_regression) {
    BoxHeadConfig head;
    head.in_channels = static_cast<int>(query_backbone_->output_channels());
    head.hidden = config_.box_head_hidden;
    box_head_ = register_module("box_head", BoxHead(head));
  }
  if (config_.delta_heads) delta_heads_ = register_module("delta_heads", DeltaHeads(DeltaHeadsConfig{config_.embedding, config_.delta_hidden}));
  queue_ = register_module("queue", MoCoQueue(config_.queue_size, config_.embedding, config_.queue_seed));
}

c10::Device PretrainModelImpl::device() const { return query_backbone_->parameters().front().device(); }

std::vector<at::Tensor> PretrainModelImpl::trainable_parameters() const {
  std::vector<at::Tensor> out = query_backbone_->parameters();
  for (const at::Tensor& p : query_projection_->parameters()) out.push_back(p);
  if (box_head_)
    for (const at::Tensor& p : box_head_->parameters()) out.push_back(p);
  if (delta_heads_)
    for (const at::Tensor& p : delta_heads_->parameters()) out.push_back(p);
  return out;
}

PretrainStepOutput PretrainModelImpl::forward(const PretrainBatch& batch, const Collectives& collectives) {
  check_batch(batch);
  const c10::Device dev = device();
  const at::TensorOptions options = at::TensorOptions().dtype(at::kFloat).device(dev);
  ViewOnDevice query{to_sparse(batch.query, options), {}, int64_tensor(batch.query.voxel_segment, dev)};
  ViewOnDevice key{to_sparse(batch.key, options), {}, int64_tensor(batch.key.voxel_segment, dev)};
  query.features = query_backbone_->forward(query.input.tensor).features();
  {
    at::NoGradGuard no_grad;
    key.features = key_backbone_->forward(key.input.tensor).features();
  }

  // Contrast groups: segments (cluster pooling) or scenes; a group must have voxels in both views to be compared.
  const bool by_cluster = config_.pooling == ContrastPooling::cluster;
  const std::int64_t groups = by_cluster ? batch.segment_count : batch.scenes();
  const at::Tensor query_group = by_cluster ? query.segment : scene_of_rows(query.input, dev);
  const at::Tensor key_group = by_cluster ? key.segment : scene_of_rows(key.input, dev);
  const at::Tensor contrasted =
      at::nonzero(occupied_groups(query_group, groups).logical_and(occupied_groups(key_group, groups))).squeeze(1);
  const at::Tensor query_embedding =
      query_projection_->forward(query.features, query_group, groups).index_select(0, contrasted);
  at::Tensor key_embedding;
  {
    at::NoGradGuard no_grad;
    key_embedding = key_projection_->forward(key.features, key_group, groups).index_select(0, contrasted);
  }
  const InfoNceResult nce = info_nce(query_embedding, key_embedding, queue_->keys(), config_.temperature);

  PretrainStepOutput out;
  out.keys = (key_embedding / key_embedding.norm(2, {1}, /*keepdim=*/true).clamp_min(1e-12)).detach();
  LocalStepSums sums{nce, at::zeros({}, options), at::zeros({}, options), 0, query.input.tensor.rows(),
                     key.input.tensor.rows()};
  if (box_head_) {
    const at::Tensor key_side =
        config_.key_view_regression_grad ? query_backbone_->forward(key.input.tensor).features() : key.features;
    std::tie(sums.box_sum, sums.foreground_rows) =
        box_regression_sum(box_head_, config_, batch, query, key, key_side, collectives);
  }
  if (delta_heads_) {
    const at::Tensor query_boxes = float_matrix(batch.query.segment_box, kBoxValues, dev).index_select(0, contrasted);
    const at::Tensor key_boxes = float_matrix(batch.key.segment_box, kBoxValues, dev).index_select(0, contrasted);
    const at::Tensor prediction = delta_heads_->forward(query_embedding, key_embedding);
    sums.delta_sum = smooth_l1(prediction, delta_targets(query_boxes, key_boxes), config_.smooth_l1_beta).sum();
  }
  reduce_and_normalise(sums, config_, static_cast<bool>(box_head_), static_cast<bool>(delta_heads_), collectives, out);
  if (out.contrastive_skipped) {
    if (batches_without_segments_ == 0)
      log::warn("pretraining batch without segments (epoch " + std::to_string(batch.epoch) + ", batch " +
                std::to_string(batch.batch_in_epoch) + "): contrastive loss is 0; later such batches are only counted");
    ++batches_without_segments_;
  }
  return out;
}

EmbeddingSpread PretrainModelImpl::queue_spread() const { return embedding_spread(queue_->keys()); }

void PretrainModelImpl::after_step(const PretrainStepOutput& output, const Collectives& collectives) {
  if (!output.keys.defined()) throw Error("after_step needs the output of forward (its keys are undefined)");
  ema_update(*key_backbone_, *query_backbone_, config_.moco_momentum);
  ema_update(*key_projection_, *query_projection_, config_.moco_momentum);
  queue_->enqueue(collectives.all_gather_rows(output.keys.to(queue_->keys().device())));
}

}  // namespace psa::trainer
