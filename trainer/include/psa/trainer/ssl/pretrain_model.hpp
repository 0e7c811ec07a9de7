#pragma once
// The PSA-SSL pretraining model: a MoCo pair of MinkUNet encoders with projection heads, the
// negative queue, and optionally the box-regression head (PSA-SC / PSA-DC) and the sc-delta heads.
// One training step is
//   out = model->forward(batch, collectives);  out.loss.backward();  optimizer.step();
//   model->after_step(out, collectives);       // EMA of the key encoder, then enqueue every rank's keys
// Everything (both encoders, heads, queue keys and write position) is registered, so torch::save / torch::load
// of the model round-trips the complete pretraining state.
#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <vector>

#include "psa/trainer/collectives.hpp"
#include "psa/trainer/data/pretrain_batch.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/ssl/box_head.hpp"
#include "psa/trainer/ssl/delta_heads.hpp"
#include "psa/trainer/ssl/embedding_spread.hpp"
#include "psa/trainer/ssl/moco_queue.hpp"
#include "psa/trainer/ssl/pretrain_model_config.hpp"
#include "psa/trainer/ssl/projection_head.hpp"

namespace psa::trainer {

struct PretrainStepOutput {
  at::Tensor loss;  // scalar total loss with grad; each term scaled by world_size / global count, so the
                    // rank-average of gradients (DDP) is the gradient of the global mean
  at::Tensor keys;  // [n, embedding] this rank's unit keys (detached), for after_step to enqueue

  // For logs: global values (summed over ranks), losses unweighted means over the global counts.
  double loss_total = 0;        // contrastive_weight * contrastive + box_weight * box + delta_weight * delta
  double loss_contrastive = 0;  // mean InfoNCE over segments (scenes for DC)
  double loss_box = 0;          // mean over foreground voxels of the summed 8-code smooth L1
  double loss_delta = 0;        // mean over segments of the summed 3-code smooth L1
  double accuracy = 0;          // share of segments whose positive key wins against every queue key
  double positive_cosine = 0;   // mean over segments of cos(query, its positive key)
  double negative_cosine = 0;   // mean over segments of the mean cos(query, queue key): high means hard negatives
  std::int64_t segments = 0;           // contrasted segments (scenes for DC); segments without voxels in a view are left out
  std::int64_t foreground_voxels = 0;  // voxels of both views with a box target
  std::int64_t query_voxels = 0;       // voxels of the query view
  std::int64_t key_voxels = 0;         // voxels of the key view
  bool contrastive_skipped = false;    // no segment anywhere: the contrastive term is 0 this step
};

class PretrainModelImpl : public torch::nn::Module {
 public:
  // Validates the configuration (psa::UsageError). Initialises the query side from the global torch generator
  // (seed it with at::manual_seed for reproducible runs), the key side as an exact copy.
  explicit PretrainModelImpl(PretrainModelConfig config = PretrainModelConfig::psa_sc());

  // One forward pass over both views on the model's device (see the class comment). Throws psa::Error with the
  // frame for an inconsistent batch (view sizes, segment ids, missing boxes on segment voxels). A batch without
  // segments gives a zero contrastive term (still connected to the graph) and counts in
  // batches_without_segments(). Every rank must call forward, also with an empty local batch, because box-head
  // batch norm and the loss normalisation communicate.
  PretrainStepOutput forward(const PretrainBatch& batch, const Collectives& collectives = local_collectives());

  // After optimizer.step(): key = m key + (1 - m) query (backbone and projection head), then enqueue
  // collectives.all_gather_rows(output.keys) (every rank's keys in rank order). Every rank must call it.
  void after_step(const PretrainStepOutput& output, const Collectives& collectives = local_collectives());

  // The parameters the optimiser updates: query backbone, query projection, box head, delta heads. (The key side
  // has requires_grad false and never gets a gradient.)
  std::vector<at::Tensor> trainable_parameters() const;

  MinkUNet& backbone() { return query_backbone_; }  // the network exported for fine-tuning
  const MinkUNet& key_backbone() const { return key_backbone_; }
  const ProjectionHead& projection() const { return query_projection_; }
  const ProjectionHead& key_projection() const { return key_projection_; }
  const MoCoQueue& queue() const { return queue_; }
  // Spread of the queue's keys (mean pairwise cosine, effective rank): whether the negatives collapse. The queue
  // is the same on every rank, so this needs no communication.
  EmbeddingSpread queue_spread() const;
  const PretrainModelConfig& config() const { return config_; }
  c10::Device device() const;
  std::int64_t batches_without_segments() const { return batches_without_segments_; }

 private:
  PretrainModelConfig config_;
  MinkUNet query_backbone_{nullptr}, key_backbone_{nullptr};
  ProjectionHead query_projection_{nullptr}, key_projection_{nullptr};
  BoxHead box_head_{nullptr};
  DeltaHeads delta_heads_{nullptr};
  MoCoQueue queue_{nullptr};
  std::int64_t batches_without_segments_ = 0;
};
TORCH_MODULE(PretrainModel);

}  // namespace psa::trainer
