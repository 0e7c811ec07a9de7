#pragma once
// MinkUNet state_dicts in two layouts, for exchange with Python (docs/interop.md has the full table):
//   native     our own module paths and kernel layout ("down1_block1.conv1.conv.weight", [K^3, in, out]);
//   minkowski  the reference MinkUNet of SegContrast / PSA-SSL on MinkowskiEngine ("stage1.1.net.0.kernel"):
//              kernels [K^3, in, out] in MinkowskiEngine's kernel-offset order (first coordinate fastest), 1x1
//              shortcut kernels [in, out], BatchNorm as "<module>.bn.{weight,bias,running_mean,running_var,
//              num_batches_tracked}".
// Our offset k = (kx*K + ky)*K + kz (z fastest). MinkowskiEngine's kernel_region iterator advances the first
// coordinate axis fastest, so for a loader that feeds (x, y, z) voxel coordinates (SegContrast, PSA-SSL
// pretraining) its offset is (kz*K + ky)*K + kx: the two differ by reversing the three kernel axes, which is its
// own inverse. For a loader that feeds (z, y, x) coordinates the orders coincide.
#include <ATen/core/Tensor.h>

#include <string>
#include <vector>

#include "psa/trainer/interop/torch_save.hpp"
#include "psa/trainer/minkunet.hpp"

namespace psa::trainer::interop {

enum class StateDictLayout { native, minkowski };
// The order in which a MinkowskiEngine loader stores voxel coordinates (its columns after the batch index).
enum class VoxelAxes { xyz, zyx };

const char* layout_name(StateDictLayout layout);
const char* axes_name(VoxelAxes axes);
// psa::UsageError listing the choices for another name.
StateDictLayout parse_layout(const std::string& name);
VoxelAxes parse_axes(const std::string& name);

struct LayoutEntry {
  std::string native;     // our parameter or buffer path; empty for reference-only tensors (num_batches_tracked)
  std::string reference;  // the reference MinkUNet's state_dict key
  int kernel_size = 0;    // 3, 2 or 1 for a convolution kernel, 0 for a BatchNorm tensor
};

// Every tensor of a MinkUNet with `config`, in the reference's registration order (stem, stage1-4, up1-4).
std::vector<LayoutEntry> minkunet_layout(const MinkUNetConfig& config);

// "[27, 4, 32]", as the import's messages and psa-export --list print shapes.
std::string shape_text(at::IntArrayRef shape);

// Our kernel [K^3, in, out] to the minkowski layout ([in, out] for K = 1) and back.
at::Tensor kernel_to_minkowski(const at::Tensor& kernel, int kernel_size, VoxelAxes axes);
at::Tensor kernel_from_minkowski(const at::Tensor& kernel, int kernel_size, VoxelAxes axes);

struct ExportOptions {
  StateDictLayout layout = StateDictLayout::minkowski;  // key names and kernel layout
  VoxelAxes axes = VoxelAxes::xyz;                      // coordinate order of the loader (minkowski only)
  std::string prefix;                                   // prepended to every key, e.g. "module.trunk.0."
};

// The model's parameters and BatchNorm statistics as a state_dict (num_batches_tracked = 0 in minkowski layout:
// our BatchNorm uses a fixed momentum and does not count batches).
TensorList export_minkunet(const MinkUNetImpl& model, const ExportOptions& options);

struct DetectedLayout {
  StateDictLayout layout = StateDictLayout::minkowski;
  std::string prefix;     // the part of the keys before "stem.0.kernel" / "stem1.conv.weight"
  MinkUNetConfig config;  // from the tensor shapes; bn_momentum and bn_eps keep their defaults
};

// Finds the MinkUNet inside a state_dict (the first key ending in "stem.0.kernel" or "stem1.conv.weight" gives
// the layout and prefix; keys without that prefix, such as heads, are not looked at) and reads its configuration
// from the shapes. Throws psa::Error listing the keys it needed for a state_dict of another architecture.
DetectedLayout detect_minkunet_layout(const TensorList& tensors);

// Copies the detected MinkUNet's tensors into `model`, strictly: every expected key present with the expected
// shape and no unexpected key under the prefix (num_batches_tracked is optional and ignored), else psa::Error
// listing the missing and unexpected keys and the shape mismatches, as PyTorch's load_state_dict(strict=True).
// `axes` is the coordinate order the file's kernels were trained with (minkowski layout only).
void import_minkunet(MinkUNetImpl& model, const TensorList& tensors, const DetectedLayout& detected, VoxelAxes axes = VoxelAxes::xyz);

}  // namespace psa::trainer::interop
