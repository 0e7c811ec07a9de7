#include "psa/trainer/interop/python_checkpoint.hpp"

#include "psa/common/error.hpp"

namespace psa::trainer::interop {

PythonCheckpoint read_python_checkpoint(const std::filesystem::path& file) {
  PythonCheckpoint c{read_torch_save_state_dict(file), {}};
  try {
    c.layout = detect_minkunet_layout(c.state.tensors);
  } catch (const Error& e) {
    throw e.with_context({file.string(), ""});
  }
  return c;
}

void load_python_checkpoint(MinkUNetImpl& model, const PythonCheckpoint& checkpoint, const std::filesystem::path& file, VoxelAxes axes) {
  try {
    import_minkunet(model, checkpoint.state.tensors, checkpoint.layout, axes);
  } catch (const Error& e) {
    throw e.with_context({file.string(), ""});
  }
}

MinkUNet load_python_minkunet(const std::filesystem::path& file, VoxelAxes axes) {
  const PythonCheckpoint c = read_python_checkpoint(file);
  MinkUNet model(c.layout.config);
  load_python_checkpoint(*model, c, file, axes);
  return model;
}

}  // namespace psa::trainer::interop
