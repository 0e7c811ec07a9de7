#pragma once
// Everything a training run needs to continue exactly where it stopped, in one libtorch archive written
// atomically (via RunDirectory::write_checkpoint):
//   format "psa-ssl/training-state", version kTrainingStateVersion
//   info/...        step, data position (epoch, batch_in_epoch of the next batch), seed, config hash, extra text
//   module/<name>   each registered module's parameters and buffers (a MoCo model's key encoder and queue are
//                   buffers or submodules of it, so they come along)
//   optimizer       the optimiser's state: for SGD (version 2) layout "sgd-by-position", groups, and per group
//                   lr, parameters and momentum<i> by parameter position, so identical runs write identical bytes;
//                   version 1 (and any other optimiser) used torch's own layout, keyed by tensor addresses
//   rng/cpu, rng/cuda<i>  the torch generators' states (dropout, random init of later modules)
// The learning-rate schedule is a function of the step (lr_schedule.hpp), so the step restores it too.
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace torch::nn {
class Module;
}  // namespace torch::nn
namespace torch::optim {
class Optimizer;
}  // namespace torch::optim

namespace psa::trainer::train {

class RunDirectory;

inline constexpr std::int64_t kTrainingStateVersion = 2;

struct TrainingStateInfo {
  std::int64_t step = 0;                     // optimiser steps completed
  std::int64_t epoch = 0;                    // data position of the next batch: its epoch ...
  std::int64_t batch_in_epoch = 0;           // ... and its index within the epoch
  std::uint64_t seed = 0;                    // the run's seed (the data order and augmentations derive from it)
  std::uint64_t config_hash = 0;             // hash of the resolved configuration; a resume under another is refused
  std::map<std::string, std::string> extra;  // caller's text values (method name, tool version, ...)
};

// The live objects a checkpoint saves from and restores into.
struct TrainingStateRefs {
  std::vector<std::pair<std::string, torch::nn::Module*>> modules;  // saved as module/<name>; names must be unique
  torch::optim::Optimizer* optimizer = nullptr;                     // may be null (evaluation-only state)
  bool restore_generators = true;  // false: restore leaves the torch generators alone (a warm start keeps its own seed)
};

// The checkpoint bytes: info, modules, optimiser and the torch generator states. Throws psa::Error on failure.
std::string serialize_training_state(const TrainingStateRefs& refs, const TrainingStateInfo& info);

// Restores modules, optimiser and generators from `file` and returns the stored info. Tensors are mapped to the
// device of each module's first parameter or buffer. Throws psa::Error naming the file for a truncated or foreign
// file, a newer version, a missing module, or weights that do not fit.
TrainingStateInfo restore_training_state(const std::filesystem::path& file, const TrainingStateRefs& refs);

// Only the info section (cheap checks before building a model).
TrainingStateInfo read_training_state_info(const std::filesystem::path& file);

// Restores the newest readable checkpoint of `run` (last.ckpt, else the step files newest first; unreadable ones
// are skipped with a warning) and returns its info; nullopt when there is none. A checkpoint written under another
// configuration hash is a psa::UsageError naming the file (start a new run folder instead).
std::optional<TrainingStateInfo> restore_newest(const RunDirectory& run, const TrainingStateRefs& refs, std::uint64_t config_hash);

}  // namespace psa::trainer::train
