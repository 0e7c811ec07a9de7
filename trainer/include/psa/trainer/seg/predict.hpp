#pragma once
// Per-point predictions of a segmentation model and their SemanticKITTI-format label files.
#include <c10/core/Device.h>

#include <cstdint>
#include <string>
#include <vector>

#include "psa/trainer/seg/seg_data.hpp"
#include "psa/trainer/seg/seg_model.hpp"

namespace psa::trainer::seg {

// Training id per point of `sample` (its point_label order): the arg-max over every class but `ignore_index`
// (which is never learned) of the logits of the point's voxel, carried through Voxelization::point_to_voxel.
// Points without a voxel (NaN/Inf) get `ignore_index`. Runs without gradients; the model's train/eval mode is
// left to the caller (evaluation wants eval()).
std::vector<std::uint16_t> predict_points(SegModelImpl& model, const SegSample& sample, const c10::Device& device,
                                          int ignore_index = 0);

// The .label bytes of a prediction: one little-endian uint32 per point, semantic = inverse[train id] in the low
// 16 bits, instance 0 (the format semantic-kitti-api's evaluate_semantics.py reads). Throws psa::Error for an id
// outside `inverse`.
std::string prediction_label_bytes(const std::vector<std::uint16_t>& train_ids, const std::vector<std::uint32_t>& inverse);

}  // namespace psa::trainer::seg
