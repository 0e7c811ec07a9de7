#pragma once
// psa-export's work: a MinkUNet from any file we read (psa-train's backbone.pt, a run folder holding one, the
// backbone inside psa-finetune's or psa-detect's model.pt, a torch.save state_dict in either layout) written as a torch.save state_dict for Python loaders or back as a
// backbone.pt (docs/interop.md).
#include <cstddef>
#include <filesystem>
#include <string>

#include "psa/trainer/interop/minkunet_layout.hpp"
#include "psa/trainer/minkunet.hpp"

namespace psa::trainer::interop {

struct BackboneExportRequest {
  std::filesystem::path input;       // backbone.pt, a psa-train run folder, a fine-tuned model.pt, or a torch.save file
  std::filesystem::path output;      // the file to write (atomically)
  std::string layout = "minkowski";  // minkowski | native (torch.save state_dicts) | backbone (psa-ssl archive)
  VoxelAxes axes = VoxelAxes::xyz;   // coordinate order of the loader that reads `output` (minkowski layout)
  VoxelAxes input_axes = VoxelAxes::xyz;  // coordinate order `input`'s kernels were trained with (minkowski input)
  std::string prefix;                // prepended to every key ("module.trunk.0." for OpenPCDet / DepthContrast)
  std::string wrap = "model";        // key of the outer dict ({"model": state_dict}); empty = the bare state_dict
};

struct BackboneExportResult {
  MinkUNetConfig config;     // the exported network
  std::size_t tensors = 0;   // entries written (0 for the backbone layout)
  std::string source;        // how the input was read, for the log: "psa-ssl checkpoint", "torch.save state_dict (...)"
};

// The MinkUNet in `input` (resolved as above); `source` receives how it was read. Throws psa::Error naming the file.
MinkUNet load_any_minkunet(const std::filesystem::path& input, VoxelAxes input_axes, std::string* source = nullptr);

// Validates the request (psa::UsageError for a bad layout or an empty output), reads, converts and writes.
BackboneExportResult export_backbone(const BackboneExportRequest& request);

// The mapping of a MinkUNet of `config` as tab-separated lines: native name, reference name, our shape, the
// reference shape (with a header line).
std::string layout_table(const MinkUNetConfig& config);

}  // namespace psa::trainer::interop
