#pragma once
// MinkUNet weights on disk: a libtorch archive with a versioned layout, written atomically.
//   format       "psa-ssl/minkunet" (string)
//   version      kCheckpointVersion (int); readers reject newer versions with a clear message
//   config/...   in_channels (int), widths and blocks (int lists), bn_momentum and bn_eps (double)
//   model        the module archive: parameters and BN running statistics, keyed by module path
//                (stem1/conv/weight, down1_block1/conv1/bn/running_mean, ...)
// Loading into a model with a different configuration fails naming both, so fine-tuning starts from exactly
// the pretrained network.
// The readers also take a state_dict written by Python's torch.save or by psa-export, in the MinkowskiEngine
// (reference) or native layout, bare or wrapped, with any key prefix (interop/minkunet_layout.hpp): its
// configuration comes from the tensor shapes, its kernels are read as trained on (x, y, z) voxel coordinates.
#include <cstdint>
#include <filesystem>

#include "psa/trainer/minkunet.hpp"

namespace psa::trainer {

inline constexpr std::int64_t kCheckpointVersion = 1;

// Writes model (parameters, buffers, config) to `file` via psa::AtomicFile. Throws psa::Error naming the file.
void save_checkpoint(const MinkUNetImpl& model, const std::filesystem::path& file);

// The configuration stored in a checkpoint.
MinkUNetConfig read_checkpoint_config(const std::filesystem::path& file);

// Restores parameters and buffers into `model`, whose configuration must equal the stored one. Throws
// psa::Error with the file for truncated or foreign files, a newer version, or a configuration mismatch.
void load_checkpoint(MinkUNetImpl& model, const std::filesystem::path& file);

// A new model built from the stored configuration with the stored weights.
MinkUNet load_minkunet(const std::filesystem::path& file);

}  // namespace psa::trainer
