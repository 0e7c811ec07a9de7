#pragma once
// Private helpers for the versioned libtorch archives this library writes (MinkUNet checkpoints, segmentation
// models): every file starts with a format string and a layout version, and both kinds store the backbone's
// configuration the same way, so one reader keeps their checks and messages identical.
#include <torch/serialize/archive.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "psa/trainer/minkunet.hpp"

namespace psa::trainer::archive {

// Reads `file` whole, parses it and checks that its format is `format` and its version lies in 1..max_version.
// `what` names the kind of file in messages ("checkpoint", "segmentation model"). Throws psa::Error naming the file.
torch::serialize::InputArchive open(const std::filesystem::path& file, std::string_view format, std::int64_t max_version,
                                    std::string_view what);

// The value stored under `key`; throws psa::Error naming the key and the file when it is absent.
c10::IValue read_value(torch::serialize::InputArchive& archive, const std::string& key, const std::filesystem::path& file,
                       std::string_view what);

void write_header(torch::serialize::OutputArchive& archive, std::string_view format, std::int64_t version);

// Adds `model`'s parameters and buffers as the "model" section, serialises the archive and writes it to `file`
// atomically. Throws psa::Error naming the file.
void write_with_model(torch::serialize::OutputArchive& archive, const torch::nn::Module& model,
                      const std::filesystem::path& file, std::string_view what);

// The backbone fields of a "config" section (in_channels, widths, blocks, bn_momentum, bn_eps).
void write_backbone_config(torch::serialize::OutputArchive& config, const MinkUNetConfig& backbone);
MinkUNetConfig read_backbone_config(torch::serialize::InputArchive& config, const std::filesystem::path& file,
                                    std::string_view what);

}  // namespace psa::trainer::archive
