#pragma once
// A MinkUNet state_dict in a torch.save file (from Python or psa-export): read, recognised and loaded, with
// the file named in every error. load_checkpoint() and read_checkpoint_config() use this for such files.
#include <filesystem>

#include "psa/trainer/interop/minkunet_layout.hpp"
#include "psa/trainer/interop/torch_save.hpp"
#include "psa/trainer/minkunet.hpp"

namespace psa::trainer::interop {

struct PythonCheckpoint {
  TorchSaveStateDict state;  // the tensors, the wrapper key and what was skipped
  DetectedLayout layout;     // layout, key prefix and MinkUNet configuration
};

// Throws psa::Error naming the file (not a torch.save file, no MinkUNet inside).
PythonCheckpoint read_python_checkpoint(const std::filesystem::path& file);

// Strict copy into `model` (see import_minkunet); `axes` is the coordinate order the kernels were trained with.
void load_python_checkpoint(MinkUNetImpl& model, const PythonCheckpoint& checkpoint, const std::filesystem::path& file,
                            VoxelAxes axes = VoxelAxes::xyz);

// A new model of the detected configuration with the file's weights.
MinkUNet load_python_minkunet(const std::filesystem::path& file, VoxelAxes axes = VoxelAxes::xyz);

}  // namespace psa::trainer::interop
