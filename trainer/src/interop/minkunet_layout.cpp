#include "psa/trainer/interop/minkunet_layout.hpp"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <map>
#include <set>

#include "psa/common/error.hpp"

namespace psa::trainer::interop {

namespace {

constexpr int kStages = 4;
const char* const kBatchNormTensors[] = {"weight", "bias", "running_mean", "running_var"};

// One conv + BatchNorm unit: our module path and the reference's paths of its convolution and BatchNorm.
struct Unit {
  std::string native, reference_conv, reference_bn;
  int kernel_size;
};

void add_residual_block(std::vector<Unit>& units, const std::string& native, const std::string& reference, bool shortcut) {
  units.push_back({native + ".conv1", reference + ".net.0", reference + ".net.1", 3});
  units.push_back({native + ".conv2", reference + ".net.3", reference + ".net.4", 3});
  if (shortcut) units.push_back({native + ".shortcut", reference + ".downsample.0", reference + ".downsample.1", 1});
}

// The reference network's modules in registration order: stem = Sequential(conv, bn, relu, conv, bn, relu);
// stage<i> = Sequential(BasicConvolutionBlock (net.0 conv, net.1 bn), ResidualBlock...); up<i> = ModuleList(
// [BasicDeconvolutionBlock, Sequential(ResidualBlock...)]); ResidualBlock.net = (conv, bn, relu, conv, bn) and
// .downsample = (conv 1x1, bn) when the width changes.
std::vector<Unit> units_of(const MinkUNetConfig& config) {
  const auto& w = config.widths;
  std::vector<Unit> units = {{"stem1", "stem.0", "stem.1", 3}, {"stem2", "stem.3", "stem.4", 3}};
  int channels = w[0];
  for (int i = 1; i <= kStages; ++i) {
    const std::string n = "down" + std::to_string(i), r = "stage" + std::to_string(i);
    units.push_back({n, r + ".0.net.0", r + ".0.net.1", 2});
    for (int b = 1; b <= config.blocks[static_cast<std::size_t>(i - 1)]; ++b) {
      const int out = w[static_cast<std::size_t>(i)];
      add_residual_block(units, n + "_block" + std::to_string(b), r + "." + std::to_string(b), channels != out);
      channels = out;
    }
  }
  for (int i = 1; i <= kStages; ++i) {
    const std::string n = "up" + std::to_string(i), r = "up" + std::to_string(i);
    const int out = w[static_cast<std::size_t>(kStages + i)];
    const int skip = w[static_cast<std::size_t>(kStages - i)];
    units.push_back({n, r + ".0.net.0", r + ".0.net.1", 2});
    channels = out + skip;
    for (int b = 1; b <= config.blocks[static_cast<std::size_t>(kStages + i - 1)]; ++b) {
      add_residual_block(units, n + "_block" + std::to_string(b), r + ".1." + std::to_string(b - 1), channels != out);
      channels = out;
    }
  }
  return units;
}

std::string name_list(const std::vector<std::string>& names) {
  std::string s;
  const std::size_t shown = std::min<std::size_t>(names.size(), 12);
  for (std::size_t i = 0; i < shown; ++i) s += (i ? ", \"" : "\"") + names[i] + "\"";
  if (names.size() > shown) s += " and " + std::to_string(names.size() - shown) + " more";
  return s;
}

// The kernel tensor reordered as [K, K, K, in, out] with its three offset axes reversed.
at::Tensor reverse_kernel_axes(const at::Tensor& kernel, int k) {
  return kernel.reshape({k, k, k, kernel.size(1), kernel.size(2)}).permute({2, 1, 0, 3, 4}).reshape(kernel.sizes()).contiguous();
}

const at::Tensor* find(const std::map<std::string, const at::Tensor*>& by_name, const std::string& key) {
  const auto it = by_name.find(key);
  return it == by_name.end() ? nullptr : it->second;
}

}  // namespace

std::string shape_text(at::IntArrayRef shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

const char* layout_name(StateDictLayout layout) { return layout == StateDictLayout::native ? "native" : "minkowski"; }
const char* axes_name(VoxelAxes axes) { return axes == VoxelAxes::xyz ? "xyz" : "zyx"; }

// The enum value of a two-valued option whose names are `name_of(first)` and `name_of(second)`.
template <typename Enum>
Enum parse_choice(const std::string& name, Enum first, Enum second, const char* (*name_of)(Enum), const char* what) {
  for (Enum e : {first, second})
    if (name == name_of(e)) return e;
  throw UsageError("unknown " + std::string(what) + " '" + name + "' (choices: " + name_of(first) + ", " + name_of(second) + ")");
}

StateDictLayout parse_layout(const std::string& name) {
  return parse_choice(name, StateDictLayout::minkowski, StateDictLayout::native, layout_name, "state_dict layout");
}

VoxelAxes parse_axes(const std::string& name) { return parse_choice(name, VoxelAxes::xyz, VoxelAxes::zyx, axes_name, "voxel axis order"); }

std::vector<LayoutEntry> minkunet_layout(const MinkUNetConfig& config) {
  config.validate();
  std::vector<LayoutEntry> entries;
  for (const Unit& u : units_of(config)) {
    entries.push_back({u.native + ".conv.weight", u.reference_conv + ".kernel", u.kernel_size});
    for (const char* t : kBatchNormTensors) entries.push_back({u.native + ".bn." + t, u.reference_bn + ".bn." + t, 0});
    entries.push_back({"", u.reference_bn + ".bn.num_batches_tracked", 0});
  }
  return entries;
}

at::Tensor kernel_to_minkowski(const at::Tensor& kernel, int kernel_size, VoxelAxes axes) {
  const std::int64_t volume = static_cast<std::int64_t>(kernel_size) * kernel_size * kernel_size;
  if (kernel.dim() != 3 || kernel.size(0) != volume)
    throw Error("kernel of shape " + shape_text(kernel.sizes()) + " is not [" + std::to_string(volume) + ", in, out]");
  if (kernel_size == 1) return kernel.squeeze(0).contiguous();
  return axes == VoxelAxes::xyz ? reverse_kernel_axes(kernel, kernel_size) : kernel.contiguous();
}

at::Tensor kernel_from_minkowski(const at::Tensor& kernel, int kernel_size, VoxelAxes axes) {
  if (kernel_size == 1) {
    if (kernel.dim() != 2) throw Error("1x1 kernel of shape " + shape_text(kernel.sizes()) + " is not [in, out]");
    return kernel.unsqueeze(0).contiguous();
  }
  const std::int64_t volume = static_cast<std::int64_t>(kernel_size) * kernel_size * kernel_size;
  if (kernel.dim() != 3 || kernel.size(0) != volume)
    throw Error("kernel of shape " + shape_text(kernel.sizes()) + " is not [" + std::to_string(volume) + ", in, out]");
  return axes == VoxelAxes::xyz ? reverse_kernel_axes(kernel, kernel_size) : kernel.contiguous();  // its own inverse
}

TensorList export_minkunet(const MinkUNetImpl& model, const ExportOptions& options) {
  std::map<std::string, at::Tensor> tensors;
  for (const auto& p : model.named_parameters()) tensors[p.key()] = p.value();
  for (const auto& b : model.named_buffers()) tensors[b.key()] = b.value();
  TensorList out;
  for (const LayoutEntry& e : minkunet_layout(model.config())) {
    if (options.layout == StateDictLayout::native) {
      if (!e.native.empty()) out.push_back({options.prefix + e.native, tensors.at(e.native).detach().clone()});
      continue;
    }
    at::Tensor value = e.native.empty() ? at::zeros({}, at::kLong) : tensors.at(e.native).detach();
    if (e.kernel_size > 0) value = kernel_to_minkowski(value, e.kernel_size, options.axes);
    out.push_back({options.prefix + e.reference, value.clone()});
  }
  return out;
}

DetectedLayout detect_minkunet_layout(const TensorList& tensors) {
  DetectedLayout d;
  bool found = false;
  for (const NamedTensor& t : tensors) {
    for (const auto& [suffix, layout] : {std::pair<std::string, StateDictLayout>{"stem.0.kernel", StateDictLayout::minkowski},
                                         {"stem1.conv.weight", StateDictLayout::native}}) {
      if (t.name.size() >= suffix.size() && t.name.compare(t.name.size() - suffix.size(), suffix.size(), suffix) == 0 &&
          (t.name.size() == suffix.size() || t.name[t.name.size() - suffix.size() - 1] == '.')) {
        d.layout = layout;
        d.prefix = t.name.substr(0, t.name.size() - suffix.size());
        found = true;
      }
    }
    if (found) break;
  }
  if (!found) {
    std::vector<std::string> names;
    for (const NamedTensor& t : tensors) names.push_back(t.name);
    throw Error("not a MinkUNet state_dict: no key ends in \"stem.0.kernel\" (MinkowskiEngine layout) or \"stem1.conv.weight\" "
                "(psa-ssl layout); its " + std::to_string(tensors.size()) + " keys: " + name_list(names));
  }
  std::map<std::string, const at::Tensor*> by_name;
  for (const NamedTensor& t : tensors) by_name.emplace(t.name, &t.value);
  const bool mink = d.layout == StateDictLayout::minkowski;
  std::vector<std::string> needed;
  // The output width of a convolution kernel, or -1 (and the key noted) when it is absent or not [.., in, out].
  auto width_of = [&](const std::string& key, int dim_in) -> std::int64_t {
    const at::Tensor* t = find(by_name, d.prefix + key);
    if (t == nullptr || t->dim() != 3) {
      needed.push_back(d.prefix + key);
      return -1;
    }
    return t->size(dim_in ? 1 : 2);
  };
  MinkUNetConfig& c = d.config;
  const std::string stem = mink ? "stem.0.kernel" : "stem1.conv.weight";
  c.in_channels = static_cast<int>(width_of(stem, 1));
  c.widths.assign(9, 0);
  c.blocks.assign(8, 0);
  c.widths[0] = static_cast<int>(width_of(stem, 0));
  for (int i = 1; i <= kStages; ++i) {
    const std::string s = std::to_string(i);
    // A stage's residual blocks: reference stage<i>.1, .2, ... (index 0 is the strided conv); ours down<i>_block1, ...
    int n = 0;
    while (by_name.count(d.prefix + (mink ? "stage" + s + "." + std::to_string(n + 1) + ".net.0.kernel"
                                          : "down" + s + "_block" + std::to_string(n + 1) + ".conv1.conv.weight")))
      ++n;
    c.blocks[static_cast<std::size_t>(i - 1)] = n;
    c.widths[static_cast<std::size_t>(i)] = static_cast<int>(
        width_of(mink ? "stage" + s + ".1.net.0.kernel" : "down" + s + "_block1.conv1.conv.weight", 0));
    n = 0;
    while (by_name.count(d.prefix + (mink ? "up" + s + ".1." + std::to_string(n) + ".net.0.kernel"
                                          : "up" + s + "_block" + std::to_string(n + 1) + ".conv1.conv.weight")))
      ++n;
    c.blocks[static_cast<std::size_t>(kStages + i - 1)] = n;
    c.widths[static_cast<std::size_t>(kStages + i)] =
        static_cast<int>(width_of(mink ? "up" + s + ".0.net.0.kernel" : "up" + s + ".conv.weight", 0));
  }
  if (!needed.empty())
    throw Error(std::string("not a MinkUNet state_dict in the ") + layout_name(d.layout) + " layout (prefix \"" + d.prefix +
                "\"): missing or malformed key(s) " + name_list(needed));
  try {
    c.validate();
  } catch (const Error& e) {
    throw Error("the MinkUNet described by the state_dict is invalid: " + e.message());
  }
  return d;
}

void import_minkunet(MinkUNetImpl& model, const TensorList& tensors, const DetectedLayout& detected, VoxelAxes axes) {
  if (!(detected.config == model.config()))
    throw Error("the state_dict holds a MinkUNet with " + detected.config.describe() + ", the model has " + model.config().describe());
  const bool mink = detected.layout == StateDictLayout::minkowski;
  std::map<std::string, const at::Tensor*> by_name;
  for (const NamedTensor& t : tensors)
    if (t.name.compare(0, detected.prefix.size(), detected.prefix) == 0) by_name.emplace(t.name.substr(detected.prefix.size()), &t.value);

  std::map<std::string, at::Tensor> targets;
  for (const auto& p : model.named_parameters()) targets[p.key()] = p.value();
  for (const auto& b : model.named_buffers()) targets[b.key()] = b.value();

  std::vector<std::string> missing, mismatched;
  std::set<std::string> used;
  std::vector<std::pair<at::Tensor, at::Tensor>> copies;  // (destination, source in our layout)
  for (const LayoutEntry& e : minkunet_layout(model.config())) {
    const std::string key = mink ? e.reference : e.native;
    if (key.empty()) continue;
    if (e.native.empty()) {  // num_batches_tracked: optional, not used
      used.insert(key);
      continue;
    }
    const at::Tensor* source = find(by_name, key);
    if (source == nullptr) {
      missing.push_back(detected.prefix + key);
      continue;
    }
    used.insert(key);
    const at::Tensor& target = targets.at(e.native);
    at::Tensor value = *source;
    const bool fits = e.kernel_size > 0 && mink
                          ? (e.kernel_size == 1 ? value.dim() == 2 && value.size(0) == target.size(1) && value.size(1) == target.size(2)
                                                : value.sizes() == target.sizes())
                          : value.sizes() == target.sizes();
    if (!fits) {
      std::vector<std::int64_t> expected(target.sizes().begin(), target.sizes().end());
      if (mink && e.kernel_size == 1) expected.erase(expected.begin());
      mismatched.push_back(detected.prefix + key + ": the file has " + shape_text(value.sizes()) + ", the model needs " + shape_text(expected));
      continue;
    }
    if (mink && e.kernel_size > 0) value = kernel_from_minkowski(value, e.kernel_size, axes);
    copies.emplace_back(target, value);
  }
  std::vector<std::string> unexpected;
  for (const auto& [key, tensor] : by_name)
    if (!used.count(key)) unexpected.push_back(detected.prefix + key);
  if (!missing.empty() || !unexpected.empty() || !mismatched.empty()) {
    std::string report = std::string("state_dict (") + layout_name(detected.layout) + " layout, prefix \"" + detected.prefix +
                         "\") does not fit the MinkUNet (" + model.config().describe() + "):";
    if (!missing.empty()) report += " missing key(s) " + name_list(missing) + ";";
    if (!unexpected.empty()) report += " unexpected key(s) " + name_list(unexpected) + ";";
    for (std::size_t i = 0; i < mismatched.size() && i < 12; ++i) report += " size mismatch for " + mismatched[i] + ";";
    if (mismatched.size() > 12) report += " and " + std::to_string(mismatched.size() - 12) + " more size mismatches;";
    report.pop_back();
    throw Error(report);
  }
  c10::NoGradGuard no_grad;
  for (auto& [target, value] : copies) target.copy_(value.to(target.scalar_type()));
}

}  // namespace psa::trainer::interop
