#include "psa/trainer/train/training_state.hpp"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Context.h>
#include <ATen/detail/CUDAHooksInterface.h>
#include <torch/nn/module.h>
#include <torch/optim/optimizer.h>
#include <torch/optim/sgd.h>
#include <torch/serialize/archive.h>

#include <bit>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/common/log.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::train {
namespace {

constexpr const char* kFormat = "psa-ssl/training-state";

std::string excerpt(const std::exception& e) {
  const auto* c10_error = dynamic_cast<const c10::Error*>(&e);
  return std::string(c10_error ? c10_error->what_without_backtrace() : e.what()).substr(0, 300);
}

std::vector<at::Generator> generators() {
  std::vector<at::Generator> out{at::detail::getDefaultCPUGenerator()};
  const auto& cuda = at::detail::getCUDAHooks();
  if (cuda.hasCUDA())
    for (int i = 0; i < cuda.getNumGPUs(); ++i) out.push_back(at::globalContext().defaultGenerator(c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(i))));
  return out;
}

std::string generator_key(std::size_t index) { return index == 0 ? "cpu" : "cuda" + std::to_string(index - 1); }

std::optional<c10::Device> device_of(torch::nn::Module& module) {
  for (const auto& p : module.parameters()) return p.device();
  for (const auto& b : module.buffers()) return b.device();
  return std::nullopt;
}

c10::IValue read_value(torch::serialize::InputArchive& archive, const std::string& key, const fs::path& file) {
  c10::IValue value;
  if (!archive.try_read(key, value)) throw Error("training state has no '" + key + "' entry", {file.string(), ""});
  return value;
}

torch::serialize::InputArchive open_archive(const fs::path& file, std::optional<c10::Device> device) {
  const std::string bytes = read_file(file);
  torch::serialize::InputArchive archive;
  try {
    std::istringstream in(bytes);
    c10::optional<c10::Device> map_to;
    if (device) map_to = *device;
    archive.load_from(in, map_to);
  } catch (const std::exception& e) {
    throw Error("cannot read training state (" + std::to_string(bytes.size()) + " bytes; truncated or not a libtorch archive): " + excerpt(e),
                {file.string(), ""});
  }
  const c10::IValue format = read_value(archive, "format", file);
  if (!format.isString() || format.toStringRef() != kFormat)
    throw Error("not a psa-ssl training state (format is not '" + std::string(kFormat) + "')", {file.string(), ""});
  const c10::IValue version = read_value(archive, "version", file);
  if (!version.isInt() || version.toInt() < 1 || version.toInt() > kTrainingStateVersion)
    throw Error("training state layout version " + (version.isInt() ? std::to_string(version.toInt()) : std::string("?")) +
                    " is not supported by this build (reads 1.." + std::to_string(kTrainingStateVersion) + ")",
                {file.string(), ""});
  return archive;
}

TrainingStateInfo read_info(torch::serialize::InputArchive& archive, const fs::path& file) {
  torch::serialize::InputArchive section;
  if (!archive.try_read("info", section)) throw Error("training state has no 'info' section", {file.string(), ""});
  TrainingStateInfo info;
  try {
    info.step = read_value(section, "step", file).toInt();
    info.epoch = read_value(section, "epoch", file).toInt();
    info.batch_in_epoch = read_value(section, "batch_in_epoch", file).toInt();
    info.seed = std::bit_cast<std::uint64_t>(read_value(section, "seed", file).toInt());
    info.config_hash = std::bit_cast<std::uint64_t>(read_value(section, "config_hash", file).toInt());
    const auto keys = read_value(section, "extra_keys", file).toList();
    const auto values = read_value(section, "extra_values", file).toList();
    if (keys.size() != values.size()) throw Error("training state extra keys and values differ in count", {file.string(), ""});
    for (std::size_t i = 0; i < keys.size(); ++i) info.extra[keys.get(i).toStringRef()] = values.get(i).toStringRef();
  } catch (const c10::Error& e) {
    throw Error("training state info has a malformed entry: " + excerpt(e), {file.string(), ""});
  }
  if (info.step < 0 || info.epoch < 0 || info.batch_in_epoch < 0)
    throw Error("training state has a negative step or data position", {file.string(), ""});
  return info;
}

// torch's Optimizer::save keys each parameter's state by its TensorImpl address, which changes from run to run, so
// two identical trainings wrote checkpoints differing in bytes. SGD's state (a momentum buffer per parameter) is
// written by position instead; other optimisers keep torch's own layout.
constexpr const char* kSgdByPosition = "sgd-by-position";

std::string state_key(const at::Tensor& parameter) { return c10::guts::to_string(parameter.unsafeGetTensorImpl()); }

void save_optimizer(const torch::optim::Optimizer& optimizer, torch::serialize::OutputArchive& o) {
  if (!dynamic_cast<const torch::optim::SGD*>(&optimizer)) {
    optimizer.save(o);
    return;
  }
  o.write("layout", c10::IValue(std::string(kSgdByPosition)));
  const auto& groups = optimizer.param_groups();
  o.write("groups", c10::IValue(static_cast<std::int64_t>(groups.size())));
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const std::string prefix = "group" + std::to_string(g) + "/";
    const auto& params = groups[g].params();
    o.write(prefix + "lr", c10::IValue(groups[g].options().get_lr()));
    o.write(prefix + "parameters", c10::IValue(static_cast<std::int64_t>(params.size())));
    for (std::size_t i = 0; i < params.size(); ++i) {
      const auto it = optimizer.state().find(state_key(params[i]));
      if (it == optimizer.state().end()) continue;  // no step taken yet
      const auto& state = static_cast<const torch::optim::SGDParamState&>(*it->second);
      if (state.momentum_buffer().defined()) o.write(prefix + "momentum" + std::to_string(i), state.momentum_buffer());
    }
  }
}

void load_optimizer(torch::optim::Optimizer& optimizer, torch::serialize::InputArchive& o, const fs::path& file) {
  c10::IValue layout;
  if (!o.try_read("layout", layout)) {
    optimizer.load(o);  // layout version 1, or an optimiser other than SGD
    return;
  }
  if (!layout.isString() || layout.toStringRef() != kSgdByPosition || !dynamic_cast<torch::optim::SGD*>(&optimizer))
    throw Error("training state optimiser layout is not '" + std::string(kSgdByPosition) + "' for an SGD optimiser",
                {file.string(), ""});
  auto& groups = optimizer.param_groups();
  const std::int64_t stored_groups = read_value(o, "groups", file).toInt();
  if (stored_groups != static_cast<std::int64_t>(groups.size()))
    throw Error("training state optimiser has " + std::to_string(stored_groups) + " parameter groups, the model " +
                    std::to_string(groups.size()),
                {file.string(), ""});
  auto& states = optimizer.state();
  states.clear();
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const std::string prefix = "group" + std::to_string(g) + "/";
    const auto& params = groups[g].params();
    const std::int64_t stored = read_value(o, prefix + "parameters", file).toInt();
    if (stored != static_cast<std::int64_t>(params.size()))
      throw Error("training state optimiser group " + std::to_string(g) + " has " + std::to_string(stored) +
                      " parameters, the model " + std::to_string(params.size()),
                  {file.string(), ""});
    groups[g].options().set_lr(read_value(o, prefix + "lr", file).toDouble());
    for (std::size_t i = 0; i < params.size(); ++i) {
      at::Tensor buffer;
      if (!o.try_read(prefix + "momentum" + std::to_string(i), buffer)) continue;
      if (!buffer.sizes().equals(params[i].sizes()))
        throw Error("training state momentum " + std::to_string(i) + " of group " + std::to_string(g) + " has shape " +
                        c10::str(buffer.sizes()) + ", its parameter " + c10::str(params[i].sizes()),
                    {file.string(), ""});
      auto state = std::make_unique<torch::optim::SGDParamState>();
      state->momentum_buffer(buffer.to(params[i].device(), params[i].scalar_type()).contiguous());
      states[state_key(params[i])] = std::move(state);
    }
  }
}

}  // namespace

std::string serialize_training_state(const TrainingStateRefs& refs, const TrainingStateInfo& info) {
  torch::serialize::OutputArchive archive;
  archive.write("format", c10::IValue(std::string(kFormat)));
  archive.write("version", c10::IValue(kTrainingStateVersion));

  torch::serialize::OutputArchive section;
  section.write("step", c10::IValue(info.step));
  section.write("epoch", c10::IValue(info.epoch));
  section.write("batch_in_epoch", c10::IValue(info.batch_in_epoch));
  section.write("seed", c10::IValue(std::bit_cast<std::int64_t>(info.seed)));
  section.write("config_hash", c10::IValue(std::bit_cast<std::int64_t>(info.config_hash)));
  c10::List<std::string> keys, values;
  for (const auto& [k, v] : info.extra) {
    keys.push_back(k);
    values.push_back(v);
  }
  section.write("extra_keys", c10::IValue(keys));
  section.write("extra_values", c10::IValue(values));
  archive.write("info", section);

  std::set<std::string> names;
  for (const auto& [name, module] : refs.modules) {
    if (!names.insert(name).second) throw Error("training state: module name '" + name + "' registered twice");
    torch::serialize::OutputArchive m;
    module->save(m);
    archive.write("module/" + name, m);
  }
  if (refs.optimizer) {
    torch::serialize::OutputArchive o;
    save_optimizer(*refs.optimizer, o);
    archive.write("optimizer", o);
  }
  auto gens = generators();
  for (std::size_t i = 0; i < gens.size(); ++i) {
    std::lock_guard<std::mutex> lock(gens[i].mutex());
    archive.write("rng/" + generator_key(i), at::Tensor(gens[i].get_state()));
  }
  std::ostringstream out;
  try {
    archive.save_to(out);
  } catch (const std::exception& e) {
    throw Error("cannot serialise the training state: " + excerpt(e));
  }
  return out.str();
}

TrainingStateInfo read_training_state_info(const fs::path& file) {
  auto archive = open_archive(file, std::nullopt);
  return read_info(archive, file);
}

TrainingStateInfo restore_training_state(const fs::path& file, const TrainingStateRefs& refs) {
  std::optional<c10::Device> device;
  if (!refs.modules.empty()) device = device_of(*refs.modules.front().second);
  auto archive = open_archive(file, device);
  const TrainingStateInfo info = read_info(archive, file);
  for (const auto& [name, module] : refs.modules) {
    torch::serialize::InputArchive m;
    if (!archive.try_read("module/" + name, m)) throw Error("training state has no module '" + name + "'", {file.string(), ""});
    // Module::load replaces tensors whatever their shape, so a checkpoint of another architecture would load
    // "successfully"; compare every shape before and after.
    const auto shapes_of = [](torch::nn::Module& mod) {
      std::vector<std::pair<std::string, std::vector<std::int64_t>>> out;
      for (const auto& p : mod.named_parameters()) out.emplace_back(p.key(), p.value().sizes().vec());
      for (const auto& b : mod.named_buffers()) out.emplace_back(b.key(), b.value().sizes().vec());
      return out;
    };
    const auto before = shapes_of(*module);
    try {
      module->load(m);
    } catch (const std::exception& e) {
      throw Error("training state module '" + name + "' does not fit the model: " + excerpt(e), {file.string(), ""});
    }
    const auto after = shapes_of(*module);
    for (std::size_t i = 0; i < before.size() && i < after.size(); ++i)
      if (before[i].second != after[i].second)
        throw Error("training state module '" + name + "' does not fit the model: " + before[i].first + " has shape " +
                        c10::str(c10::IntArrayRef(after[i].second)) + " in the file, " + c10::str(c10::IntArrayRef(before[i].second)) +
                        " in the model",
                    {file.string(), ""});
  }
  if (refs.optimizer) {
    torch::serialize::InputArchive o;
    if (!archive.try_read("optimizer", o)) throw Error("training state has no optimiser section", {file.string(), ""});
    try {
      load_optimizer(*refs.optimizer, o, file);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      throw Error("training state optimiser does not fit (other parameters?): " + excerpt(e), {file.string(), ""});
    }
  }
  if (!refs.restore_generators) return info;
  auto gens = generators();
  for (std::size_t i = 0; i < gens.size(); ++i) {
    at::Tensor state;
    if (!archive.try_read("rng/" + generator_key(i), state)) {
      if (i == 0) throw Error("training state has no CPU generator state", {file.string(), ""});
      continue;  // saved on a machine with fewer GPUs: that generator keeps its seed
    }
    std::lock_guard<std::mutex> lock(gens[i].mutex());
    try {
      gens[i].set_state(state.cpu());
    } catch (const std::exception& e) {
      throw Error("training state generator '" + generator_key(i) + "' is malformed: " + excerpt(e), {file.string(), ""});
    }
  }
  return info;
}

std::optional<TrainingStateInfo> restore_newest(const RunDirectory& run, const TrainingStateRefs& refs, std::uint64_t config_hash) {
  for (const fs::path& file : run.resume_candidates()) {
    TrainingStateInfo info;
    try {
      info = read_training_state_info(file);
    } catch (const Error& e) {
      log::warn("skipping unreadable checkpoint: " + std::string(e.what()));
      continue;
    }
    if (info.config_hash != config_hash)
      throw UsageError("checkpoint was written under another configuration (config hash " + to_hex(info.config_hash) + ", this run " +
                           to_hex(config_hash) + "); start a new run folder instead of --resume",
                       {file.string(), ""});
    return restore_training_state(file, refs);
  }
  return std::nullopt;
}

}  // namespace psa::trainer::train
