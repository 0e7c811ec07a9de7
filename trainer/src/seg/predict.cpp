#include "psa/trainer/seg/predict.hpp"

#include <ATen/ATen.h>
#include <ATen/core/grad_mode.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <limits>

#include "psa/common/error.hpp"
#include "psa/trainer/sparse_tensor.hpp"

namespace psa::trainer::seg {

std::vector<std::uint16_t> predict_points(SegModelImpl& model, const SegSample& sample, const c10::Device& device, int ignore_index) {
  const std::size_t points = sample.point_label.size();
  if (sample.voxels.point_to_voxel.size() != points)
    throw Error("sample has " + std::to_string(points) + " labelled points but " + std::to_string(sample.voxels.point_to_voxel.size()) +
                    " point-to-voxel entries",
                {"", sample.frame_id});
  std::vector<std::uint16_t> out(points, static_cast<std::uint16_t>(std::max(ignore_index, 0)));
  if (sample.voxels.voxels() == 0) return out;
  at::NoGradGuard no_grad;
  const VoxelBatch batch = make_voxel_batch({&sample.voxels}, at::TensorOptions().dtype(at::kFloat).device(device));
  at::Tensor logits = model.forward(batch.tensor);
  if (ignore_index >= 0 && ignore_index < logits.size(1))
    logits.select(1, ignore_index).fill_(-std::numeric_limits<float>::infinity());
  const at::Tensor voxel_class = logits.argmax(1).to(at::kCPU, at::kLong).contiguous();
  const std::int64_t* cls = voxel_class.data_ptr<std::int64_t>();
  for (std::size_t i = 0; i < points; ++i) {
    const std::int64_t v = sample.voxels.point_to_voxel[i];
    if (v >= 0) out[i] = static_cast<std::uint16_t>(cls[v]);
  }
  return out;
}

std::string prediction_label_bytes(const std::vector<std::uint16_t>& train_ids, const std::vector<std::uint32_t>& inverse) {
  static_assert(std::endian::native == std::endian::little, ".label files are little-endian");
  std::string bytes(train_ids.size() * sizeof(std::uint32_t), '\0');
  for (std::size_t i = 0; i < train_ids.size(); ++i) {
    if (train_ids[i] >= inverse.size())
      throw Error("point " + std::to_string(i) + " has training id " + std::to_string(train_ids[i]) + ", the inverse map covers 0.." +
                  std::to_string(inverse.size() - 1));
    const std::uint32_t raw = inverse[train_ids[i]] & 0xFFFFu;
    std::memcpy(bytes.data() + i * sizeof raw, &raw, sizeof raw);
  }
  return bytes;
}

}  // namespace psa::trainer::seg
