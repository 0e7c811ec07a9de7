#include "psa/trainer/interop/backbone_export.hpp"

#include <ATen/ATen.h>

#include <map>

#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/det/detection_model.hpp"
#include "psa/trainer/interop/python_checkpoint.hpp"
#include "psa/trainer/interop/torch_save.hpp"
#include "psa/trainer/seg/seg_model.hpp"

namespace psa::trainer::interop {

namespace fs = std::filesystem;

MinkUNet load_any_minkunet(const fs::path& input, VoxelAxes input_axes, std::string* source) {
  fs::path file = input;
  if (fs::is_directory(input)) {
    file = input / "backbone.pt";
    if (!fs::is_regular_file(file)) throw Error("folder has no backbone.pt (is it a psa-train run folder?)", {input.string(), ""});
  }
  if (checkpoint_file_kind(file) == CheckpointFileKind::torch_save) {
    const PythonCheckpoint c = read_python_checkpoint(file);
    MinkUNet model(c.layout.config);
    load_python_checkpoint(*model, c, file, input_axes);
    if (source != nullptr)
      *source = std::string("torch.save state_dict (") + layout_name(c.layout.layout) + " layout, prefix \"" + c.layout.prefix +
                "\", " + (c.state.wrapper.empty() ? std::string("bare") : "under \"" + c.state.wrapper + "\"") + ", " +
                std::to_string(c.state.tensors.size()) + " tensors)";
    return model;
  }
  // A backbone.pt, else the backbone inside a fine-tuned model (psa-finetune's or psa-detect's model.pt).
  try {
    MinkUNet model = load_minkunet(file);
    if (source != nullptr) *source = "psa-ssl checkpoint";
    return model;
  } catch (const Error& as_backbone) {
    try {
      MinkUNet model = seg::load_seg_model(file)->backbone();
      if (source != nullptr) *source = "the backbone of a psa-finetune model";
      return model;
    } catch (const Error&) {
    }
    try {
      MinkUNet model = det::load_detection_model(file)->backbone();
      if (source != nullptr) *source = "the backbone of a psa-detect model";
      return model;
    } catch (const Error&) {
    }
    throw as_backbone;
  }
}

BackboneExportResult export_backbone(const BackboneExportRequest& request) {
  if (request.layout != "minkowski" && request.layout != "native" && request.layout != "backbone")
    throw UsageError("unknown --layout '" + request.layout + "' (choices: minkowski, native, backbone)");
  if (request.output.empty()) throw UsageError("no output file given");
  BackboneExportResult result;
  MinkUNet model = load_any_minkunet(request.input, request.input_axes, &result.source);
  model->to(at::kCPU);
  result.config = model->config();
  if (request.layout == "backbone") {
    save_checkpoint(*model, request.output);
    return result;
  }
  ExportOptions options;
  options.layout = parse_layout(request.layout);
  options.axes = request.axes;
  options.prefix = request.prefix;
  const TensorList tensors = export_minkunet(*model, options);
  write_torch_save_state_dict(tensors, request.wrap, request.output);
  result.tensors = tensors.size();
  return result;
}

std::string layout_table(const MinkUNetConfig& config) {
  MinkUNet model(config);
  std::map<std::string, at::Tensor> ours;
  for (const auto& p : model->named_parameters()) ours[p.key()] = p.value();
  for (const auto& b : model->named_buffers()) ours[b.key()] = b.value();
  std::string out = "native\treference\tnative_shape\treference_shape\n";
  for (const LayoutEntry& e : minkunet_layout(config)) {
    if (e.native.empty()) {
      out += "-\t" + e.reference + "\t-\t[]\n";
      continue;
    }
    const at::Tensor& t = ours.at(e.native);
    const at::Tensor ref = e.kernel_size > 0 ? kernel_to_minkowski(t, e.kernel_size, VoxelAxes::xyz) : t;
    out += e.native + "\t" + e.reference + "\t" + shape_text(t.sizes()) + "\t" + shape_text(ref.sizes()) + "\n";
  }
  return out;
}

}  // namespace psa::trainer::interop
