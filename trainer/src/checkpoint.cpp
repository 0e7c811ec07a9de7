#include "psa/trainer/checkpoint.hpp"

#include <torch/serialize/archive.h>

#include <sstream>
#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

constexpr const char* kFormat = "psa-ssl/minkunet";

std::vector<std::int64_t> to_int64(const std::vector<int>& v) { return {v.begin(), v.end()}; }

std::vector<int> to_int(const std::vector<std::int64_t>& v) {
  std::vector<int> out;
  for (std::int64_t x : v) out.push_back(static_cast<int>(x));
  return out;
}

c10::IValue read_value(torch::serialize::InputArchive& archive, const std::string& key, const std::filesystem::path& file) {
  c10::IValue value;
  if (!archive.try_read(key, value)) throw Error("checkpoint has no '" + key + "' entry (not a psa-ssl MinkUNet checkpoint?)", {file.string(), ""});
  return value;
}

// Opens the archive and checks format and version; the returned archive is ready for the config and model.
torch::serialize::InputArchive open_archive(const std::filesystem::path& file) {
  const std::string bytes = read_file(file);
  torch::serialize::InputArchive archive;
  try {
    std::istringstream in(bytes);
    archive.load_from(in);
  } catch (const std::exception& e) {
    throw Error("cannot read checkpoint (" + std::to_string(bytes.size()) + " bytes; truncated or not a libtorch archive): " +
                    std::string(e.what()).substr(0, 200),
                {file.string(), ""});
  }
  const c10::IValue format = read_value(archive, "format", file);
  if (!format.isString() || format.toStringRef() != kFormat)
    throw Error("checkpoint format is not '" + std::string(kFormat) + "'", {file.string(), ""});
  const c10::IValue version = read_value(archive, "version", file);
  if (!version.isInt()) throw Error("checkpoint version is not an integer", {file.string(), ""});
  if (version.toInt() > kCheckpointVersion || version.toInt() < 1)
    throw Error("checkpoint layout version " + std::to_string(version.toInt()) + " is not supported by this build (reads 1.." +
                    std::to_string(kCheckpointVersion) + ")",
                {file.string(), ""});
  return archive;
}

MinkUNetConfig read_config(torch::serialize::InputArchive& archive, const std::filesystem::path& file) {
  torch::serialize::InputArchive config;
  if (!archive.try_read("config", config)) throw Error("checkpoint has no 'config' section", {file.string(), ""});
  MinkUNetConfig c;
  try {
    c.in_channels = static_cast<int>(read_value(config, "in_channels", file).toInt());
    c.widths = to_int(read_value(config, "widths", file).toIntVector());
    c.blocks = to_int(read_value(config, "blocks", file).toIntVector());
    c.bn_momentum = read_value(config, "bn_momentum", file).toDouble();
    c.bn_eps = read_value(config, "bn_eps", file).toDouble();
  } catch (const c10::Error& e) {
    throw Error("checkpoint config has a malformed entry: " + std::string(e.what_without_backtrace()), {file.string(), ""});
  }
  return c;
}

}  // namespace

void save_checkpoint(const MinkUNetImpl& model, const std::filesystem::path& file) {
  const MinkUNetConfig& c = model.config();
  torch::serialize::OutputArchive archive;
  archive.write("format", c10::IValue(std::string(kFormat)));
  archive.write("version", c10::IValue(kCheckpointVersion));
  torch::serialize::OutputArchive config;
  config.write("in_channels", c10::IValue(static_cast<std::int64_t>(c.in_channels)));
  config.write("widths", c10::IValue(to_int64(c.widths)));
  config.write("blocks", c10::IValue(to_int64(c.blocks)));
  config.write("bn_momentum", c10::IValue(c.bn_momentum));
  config.write("bn_eps", c10::IValue(c.bn_eps));
  archive.write("config", config);
  torch::serialize::OutputArchive weights;
  model.save(weights);
  archive.write("model", weights);
  std::ostringstream out;
  try {
    archive.save_to(out);
  } catch (const std::exception& e) {
    throw Error("cannot serialise the model: " + std::string(e.what()).substr(0, 200), {file.string(), ""});
  }
  write_file_atomic(file, out.str());
}

MinkUNetConfig read_checkpoint_config(const std::filesystem::path& file) {
  torch::serialize::InputArchive archive = open_archive(file);
  return read_config(archive, file);
}

void load_checkpoint(MinkUNetImpl& model, const std::filesystem::path& file) {
  torch::serialize::InputArchive archive = open_archive(file);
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
