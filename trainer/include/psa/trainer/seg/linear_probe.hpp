#pragma once
// The linear probe, the standard readout of a self-supervised representation: the backbone is frozen, its
// per-voxel features are computed once per frame, and only a linear classifier (features -> classes) is trained
// on them. What it measures is how linearly separable the classes are in the backbone's feature space, which is
// cheap enough (seconds per backbone) to repeat over seeds where full fine-tuning is not.
//
// Feature extraction normalises batch norm in one of two ways (ProbeNorm): `frame` uses each frame's own batch
// statistics, the same rule for every backbone, so a random-init backbone (whose stored statistics are the
// initial 0 / 1 and mean nothing) is compared on equal terms; `stored` uses the running statistics in the
// checkpoint, i.e. the backbone exactly as fine-tuning would receive it.
#include <ATen/ATen.h>
#include <c10/core/Device.h>

#include <cstdint>
#include <string>
#include <vector>

#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/seg/seg_data.hpp"

namespace psa::trainer::seg {

enum class ProbeNorm { frame, stored };
// "frame" | "stored"; psa::UsageError naming both otherwise.
ProbeNorm parse_probe_norm(const std::string& name);
std::string to_string(ProbeNorm norm);

struct LinearProbeParams {
  int epochs = 40;                         // passes of Adam over the training voxels
  std::int64_t batch_size = 4096;          // voxels per optimiser step
  double lr = 0.01;                        // Adam learning rate (features are standardised first)
  double weight_decay = 0.0;               // L2 penalty on the weights (not the bias)
  std::int64_t max_voxels_per_frame = 20000;  // training voxels drawn per frame, uniformly without replacement; 0 = all
  bool class_balanced = false;             // weight the loss by 1 / sqrt(class frequency), normalised to mean 1
  std::uint64_t seed = 0;                  // voxel sampling, initialisation and batch order

  // psa::UsageError naming the field for epochs < 1, batch_size < 1, lr <= 0 or not finite, weight_decay < 0,
  // max_voxels_per_frame < 0.
  void validate() const;
};

// Per-voxel features [sample.voxels.voxels(), C] of the frozen backbone (float, on the CPU), without gradients.
// The backbone's train/eval mode is restored afterwards. `frame` norm runs batch norm on the frame's statistics
// (the running statistics are left as they were).
at::Tensor backbone_features(MinkUNetImpl& backbone, const SegSample& sample, const c10::Device& device, ProbeNorm norm);

// Up to `max_rows` row indices of [0, rows), drawn uniformly without replacement from `seed`, ascending;
// all rows when max_rows is 0 or >= rows.
std::vector<std::int64_t> sample_rows(std::int64_t rows, std::int64_t max_rows, std::uint64_t seed);

struct LinearProbe {
  at::Tensor mean, inv_std;   // [C] standardisation from the training features
  at::Tensor weight, bias;    // [classes, C], [classes]
  int ignore_index = 0;       // never predicted

  // Logits [rows, classes] of raw (unstandardised) features [rows, C].
  at::Tensor logits(const at::Tensor& features) const;
  // Arg-max class per row over every class but ignore_index.
  at::Tensor predict(const at::Tensor& features) const;
};

struct LinearProbeReport {
  std::int64_t voxels = 0;             // training rows used (ignored labels dropped)
  std::vector<double> epoch_loss;      // mean cross entropy per epoch
  double train_accuracy = 0;           // on the training rows after the last epoch
  double seconds = 0;                  // optimisation wall time
};

// Trains the probe on `features` [N, C] (float) and `labels` [N] (int64 training ids in [0, num_classes)). Rows
// whose label is ignore_index are dropped. Throws psa::UsageError for mismatched sizes, non-finite features,
// labels out of range, num_classes < 2, or when no row with a learnable label remains.
LinearProbe train_linear_probe(const at::Tensor& features, const at::Tensor& labels, int num_classes, int ignore_index,
                               const LinearProbeParams& params, LinearProbeReport* report = nullptr);

// Training id per point of `sample` from the probe's voxel predictions (points without a voxel: ignore_index).
std::vector<std::uint16_t> probe_predict_points(const LinearProbe& probe, const at::Tensor& voxel_features, const SegSample& sample);

}  // namespace psa::trainer::seg
