#pragma once
// Max pooling of voxel features by an arbitrary id per voxel: per scene (the batch index; DepthContrast) or
// per cluster (SegContrast's segment pooling). Gradients flow to the row that won each (segment, channel).
#include <ATen/core/Tensor.h>

#include <cstdint>

#include "psa/trainer/coordinate_manager.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer {

// features [N, C], segment_ids [N] integer on the same device. Returns [segments, C]: the channel-wise max over
// the rows of each segment. Rows with a negative id (noise, unclustered) are skipped; a segment with no rows
// gives zeros; an id >= segments throws psa::Error. Ties go to the lowest row (CPU kernels).
at::Tensor segment_max_pool(const at::Tensor& features, const at::Tensor& segment_ids, std::int64_t segments,
                            ComputeBackend backend = ComputeBackend::automatic);

// Per-scene max pooling: [batch_size, C].
at::Tensor global_max_pool(const SparseTensor& x);

}  // namespace psa::trainer
