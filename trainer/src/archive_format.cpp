#include "archive_format.hpp"

#include <sstream>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::trainer::archive {

namespace {

ErrorContext in_file(const std::filesystem::path& file) { return {file.string(), ""}; }

std::vector<int> to_int(const std::vector<std::int64_t>& v) {
  std::vector<int> out;
  for (std::int64_t x : v) out.push_back(static_cast<int>(x));
  return out;
}

}  // namespace

c10::IValue read_value(torch::serialize::InputArchive& archive, const std::string& key, const std::filesystem::path& file,
                       std::string_view what) {
  c10::IValue value;
  if (!archive.try_read(key, value)) throw Error(std::string(what) + " has no '" + key + "' entry", in_file(file));
  return value;
}

torch::serialize::InputArchive open(const std::filesystem::path& file, std::string_view format, std::int64_t max_version,
                                    std::string_view what) {
  const std::string bytes = read_file(file);
  torch::serialize::InputArchive archive;
  try {
    std::istringstream in(bytes);
    archive.load_from(in);
  } catch (const std::exception& e) {
    throw Error("cannot read " + std::string(what) + " (" + std::to_string(bytes.size()) +
                    " bytes; truncated or not a libtorch archive): " + std::string(e.what()).substr(0, 200),
                in_file(file));
  }
  c10::IValue stored_format;
  if (!archive.try_read("format", stored_format))
    throw Error(std::string(what) + " has no 'format' entry (not a psa-ssl '" + std::string(format) + "' file?)", in_file(file));
  if (!stored_format.isString() || stored_format.toStringRef() != format)
    throw Error(std::string(what) + " format is not '" + std::string(format) + "'" +
                    (stored_format.isString() ? " (it is '" + stored_format.toStringRef() + "')" : std::string()),
                in_file(file));
  const c10::IValue version = read_value(archive, "version", file, what);
  if (!version.isInt() || version.toInt() < 1 || version.toInt() > max_version)
    throw Error(std::string(what) + " layout version " + (version.isInt() ? std::to_string(version.toInt()) : std::string("?")) +
                    " is not supported by this build (reads 1.." + std::to_string(max_version) + ")",
                in_file(file));
  return archive;
}

void write_header(torch::serialize::OutputArchive& archive, std::string_view format, std::int64_t version) {
  archive.write("format", c10::IValue(std::string(format)));
  archive.write("version", c10::IValue(version));
}

void write_with_model(torch::serialize::OutputArchive& archive, const torch::nn::Module& model,
                      const std::filesystem::path& file, std::string_view what) {
  torch::serialize::OutputArchive weights;
  model.save(weights);
  archive.write("model", weights);
  std::ostringstream out;
  try {
    archive.save_to(out);
  } catch (const std::exception& e) {
    throw Error("cannot serialise the " + std::string(what) + ": " + std::string(e.what()).substr(0, 200), in_file(file));
  }
  write_file_atomic(file, out.str());
}

void write_backbone_config(torch::serialize::OutputArchive& config, const MinkUNetConfig& c) {
  config.write("in_channels", c10::IValue(static_cast<std::int64_t>(c.in_channels)));
  config.write("widths", c10::IValue(std::vector<std::int64_t>(c.widths.begin(), c.widths.end())));
  config.write("blocks", c10::IValue(std::vector<std::int64_t>(c.blocks.begin(), c.blocks.end())));
  config.write("bn_momentum", c10::IValue(c.bn_momentum));
  config.write("bn_eps", c10::IValue(c.bn_eps));
}

MinkUNetConfig read_backbone_config(torch::serialize::InputArchive& config, const std::filesystem::path& file,
                                    std::string_view what) {
  MinkUNetConfig c;
  try {
    c.in_channels = static_cast<int>(read_value(config, "in_channels", file, what).toInt());
    c.widths = to_int(read_value(config, "widths", file, what).toIntVector());
    c.blocks = to_int(read_value(config, "blocks", file, what).toIntVector());
    c.bn_momentum = read_value(config, "bn_momentum", file, what).toDouble();
    c.bn_eps = read_value(config, "bn_eps", file, what).toDouble();
  } catch (const c10::Error& e) {
    throw Error(std::string(what) + " config has a malformed entry: " + std::string(e.what_without_backtrace()).substr(0, 200),
                in_file(file));
  }
  return c;
}

}  // namespace psa::trainer::archive
