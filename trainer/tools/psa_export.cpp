// psa-export: a pretrained MinkUNet (psa-train's backbone.pt or run folder, or a torch.save state_dict) written as
// a state_dict that Python's torch.load reads: the reference MinkowskiEngine MinkUNet's names and kernel layout
// for SegContrast / DepthContrast / OpenPCDet, or our own names; or back into a backbone.pt (docs/interop.md).
#include <cstdio>
#include <string>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/trainer/interop/backbone_export.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Export a MinkUNet backbone for Python (torch.load) or import one back (docs/interop.md)", "psa-export"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);
  psa::trainer::interop::BackboneExportRequest request;
  std::string input, output, axes = "xyz", input_axes = "xyz", wrap = "model", list_variant;
  app.add_option("input", input, "backbone.pt, a psa-train run folder, psa-finetune's or psa-detect's model.pt, or a torch.save state_dict (.pth)");
  app.add_option("output", output, "File to write");
  app.add_option("--layout", request.layout, "minkowski (reference names and kernels), native (ours) or backbone (a backbone.pt)")
      ->capture_default_str();
  app.add_option("--axes", axes, "Voxel coordinate order of the loader: xyz (SegContrast, PSA-SSL) or zyx")->capture_default_str();
  app.add_option("--input-axes", input_axes, "Coordinate order a minkowski-layout input was trained with")->capture_default_str();
  app.add_option("--prefix", request.prefix, "Prefix for every key, e.g. module.trunk.0.");
  app.add_option("--wrap", wrap, "Key of the outer dict, or 'none' for the bare state_dict")->capture_default_str();
  app.add_option("--list", list_variant, "Print the name mapping of a MinkUNet variant (or of INPUT's network with 'input') and exit");

  return psa::cli::run(app, argc, argv, common, [&]() -> int {
    namespace interop = psa::trainer::interop;
    request.axes = interop::parse_axes(axes);
    request.input_axes = interop::parse_axes(input_axes);
    request.wrap = wrap == "none" ? std::string() : wrap;
    if (!list_variant.empty()) {
      const psa::trainer::MinkUNetConfig config = list_variant == "input"
                                                      ? interop::load_any_minkunet(input, request.input_axes)->config()
                                                      : psa::trainer::minkunet_variant(list_variant);
      std::fputs(interop::layout_table(config).c_str(), stdout);
      return 0;
    }
    if (input.empty() || output.empty()) throw psa::UsageError("INPUT and OUTPUT are required (or --list VARIANT)");
    request.input = input;
    request.output = output;
    const interop::BackboneExportResult result = interop::export_backbone(request);
    psa::log::info("psa-export: read " + input + " (" + result.source + "), MinkUNet " + result.config.describe() + "; wrote " +
                   output + " (" + request.layout + " layout" +
                   (request.layout == "backbone" ? std::string() : ", " + std::to_string(result.tensors) + " tensors, axes " + axes) + ")");
    return 0;
  });
}
