#include "psa/trainer/checkpoint.hpp"

#include <torch/serialize/archive.h>

#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/interop/python_checkpoint.hpp"
#include "archive_format.hpp"

namespace psa::trainer {

namespace {

constexpr const char* kFormat = "psa-ssl/minkunet";
constexpr const char* kWhat = "checkpoint";

MinkUNetConfig read_config(torch::serialize::InputArchive& archive, const std::filesystem::path& file) {
  torch::serialize::InputArchive config;
  if (!archive.try_read("config", config)) throw Error("checkpoint has no 'config' section", {file.string(), ""});
  return archive::read_backbone_config(config, file, kWhat);
}

bool is_torch_save(const std::filesystem::path& file) {
  return interop::checkpoint_file_kind(file) == interop::CheckpointFileKind::torch_save;
}

}  // namespace

void save_checkpoint(const MinkUNetImpl& model, const std::filesystem::path& file) {
  torch::serialize::OutputArchive archive;
  archive::write_header(archive, kFormat, kCheckpointVersion);
  torch::serialize::OutputArchive config;
  archive::write_backbone_config(config, model.config());
  archive.write("config", config);
  archive::write_with_model(archive, model, file, kWhat);
}

MinkUNetConfig read_checkpoint_config(const std::filesystem::path& file) {
  if (is_torch_save(file)) return interop::read_python_checkpoint(file).layout.config;
  torch::serialize::InputArchive archive = archive::open(file, kFormat, kCheckpointVersion, kWhat);
  return read_config(archive, file);
}

void load_checkpoint(MinkUNetImpl& model, const std::filesystem::path& file) {
  if (is_torch_save(file)) {
    interop::load_python_checkpoint(model, interop::read_python_checkpoint(file), file, interop::VoxelAxes::xyz);
    return;
  }
  torch::serialize::InputArchive archive = archive::open(file, kFormat, kCheckpointVersion, kWhat);
  const MinkUNetConfig stored = read_config(archive, file);
  if (!(stored == model.config()))
    throw Error("checkpoint holds a MinkUNet with " + stored.describe() + ", the model has " + model.config().describe(), {file.string(), ""});
  torch::serialize::InputArchive weights;
  if (!archive.try_read("model", weights)) throw Error("checkpoint has no 'model' section", {file.string(), ""});
  try {
    model.load(weights);
  } catch (const c10::Error& e) {
    throw Error("checkpoint weights do not fit the model: " + std::string(e.what_without_backtrace()).substr(0, 300), {file.string(), ""});
  }
}

MinkUNet load_minkunet(const std::filesystem::path& file) {
  MinkUNet model(read_checkpoint_config(file));
  load_checkpoint(*model, file);
  return model;
}

}  // namespace psa::trainer
