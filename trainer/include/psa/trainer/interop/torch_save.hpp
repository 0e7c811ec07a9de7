#pragma once
// torch.save files (PyTorch's zip format: `<archive>/data.pkl` plus one `<archive>/data/<key>` record per
// storage), read and written without Python. This is what `torch.load` and `torch.save` exchange, as opposed to
// the libtorch archives psa-ssl writes for its own checkpoints (TorchScript-style, readable only from C++).
// Writing uses libtorch's pickler; reading uses our own pickle parser (psa/data/torch_pickle.hpp), because
// libtorch's unpickler rejects opcodes that Python's pickler emits (SETITEM for one-entry dicts, BUILD on a
// state_dict's OrderedDict with its _metadata).
#include <ATen/core/Tensor.h>

#include <filesystem>
#include <string>
#include <vector>

namespace psa::trainer::interop {

struct NamedTensor {
  std::string name;
  at::Tensor value;
};
using TensorList = std::vector<NamedTensor>;

enum class CheckpointFileKind { psa_archive, torch_save, other };

// Looks at the zip records of `file`: a TorchScript-style libtorch archive (psa-ssl's backbone.pt) has
// constants.pkl, a torch.save file only data.pkl; anything else (not a zip, truncated) is `other`.
CheckpointFileKind checkpoint_file_kind(const std::filesystem::path& file);

struct TorchSaveStateDict {
  TensorList tensors;                // the state_dict's tensors in file order, contiguous CPU copies
  std::string wrapper;               // "" when the file is the state_dict, else the key it sits under ("model", ...)
  std::vector<std::string> skipped;  // entries beside the tensors that were left out ("epoch", "optimizer", ...)
};

// The state_dict in a torch.save file: the top-level dict when it holds tensors, else the first of "model",
// "state_dict", "model_state", "net", "network" that is a dict of tensors. Throws psa::Error naming the file for
// a file that is not a torch.save zip, a truncated record, a big-endian file, or no state_dict inside.
TorchSaveStateDict read_torch_save_state_dict(const std::filesystem::path& file);

// Writes `tensors` (any device, any order: kept) as a dict that Python's torch.load returns as a plain dict, or as
// {wrapper: dict} when `wrapper` is not empty; atomically (temp file + rename). Throws psa::Error naming the file.
void write_torch_save_state_dict(const TensorList& tensors, const std::string& wrapper, const std::filesystem::path& file);

}  // namespace psa::trainer::interop
