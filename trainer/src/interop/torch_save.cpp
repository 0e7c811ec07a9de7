#include "psa/trainer/interop/torch_save.hpp"

#include <ATen/ATen.h>
#include <caffe2/serialize/inline_container.h>
#include <torch/csrc/jit/serialization/pickle.h>

#include <cstring>
#include <map>
#include <memory>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/data/torch_pickle.hpp"

namespace psa::trainer::interop {

namespace fs = std::filesystem;
namespace pk = psa::data::pickle;

namespace {

ErrorContext in_file(const fs::path& file) { return {file.string(), ""}; }

std::unique_ptr<caffe2::serialize::PyTorchStreamReader> open_zip(const fs::path& file) {
  if (!fs::is_regular_file(file)) throw Error("no such file", in_file(file));
  try {
    return std::make_unique<caffe2::serialize::PyTorchStreamReader>(file.string());
  } catch (const c10::Error& e) {
    throw Error("not a PyTorch zip file (truncated, or written by something else): " +
                    std::string(e.what_without_backtrace()).substr(0, 160),
                in_file(file));
  }
}

at::ScalarType scalar_type(const std::string& dtype) {
  static const std::map<std::string, at::ScalarType> types = {
      {"float32", at::kFloat}, {"float64", at::kDouble}, {"float16", at::kHalf}, {"bfloat16", at::kBFloat16},
      {"int64", at::kLong},    {"int32", at::kInt},      {"int16", at::kShort}, {"int8", at::kChar},
      {"uint8", at::kByte},    {"bool", at::kBool}};
  return types.at(dtype);
}

// Storages are read once each: several tensors may view one storage.
class StorageReader {
 public:
  StorageReader(caffe2::serialize::PyTorchStreamReader& zip, const fs::path& file) : zip_(zip), file_(file) {}

  at::Tensor tensor(const pk::TensorRef& ref, const std::string& name) {
    auto it = storages_.find(ref.storage_key);
    if (it == storages_.end()) it = storages_.emplace(ref.storage_key, read_storage(ref, name)).first;
    const at::Tensor& storage = it->second;
    if (storage.numel() != ref.storage_numel)
      throw Error("tensor '" + name + "': storage " + ref.storage_key + " is used with " + std::to_string(ref.storage_numel) +
                      " and " + std::to_string(storage.numel()) + " elements",
                  in_file(file_));
    return storage.as_strided(ref.size, ref.stride, ref.offset).clone(at::MemoryFormat::Contiguous);
  }

 private:
  at::Tensor read_storage(const pk::TensorRef& ref, const std::string& name) {
    const std::string record = "data/" + ref.storage_key;
    if (!zip_.hasRecord(record)) throw Error("tensor '" + name + "': record " + record + " is missing", in_file(file_));
    at::DataPtr data;
    std::size_t bytes = 0;
    try {
      std::tie(data, bytes) = zip_.getRecord(record);
    } catch (const c10::Error& e) {
      throw Error("tensor '" + name + "': cannot read record " + record + ": " + std::string(e.what_without_backtrace()).substr(0, 160),
                  in_file(file_));
    }
    const std::int64_t expected = ref.storage_numel * pk::dtype_size(ref.dtype);
    if (static_cast<std::int64_t>(bytes) != expected)
      throw Error("tensor '" + name + "': record " + record + " has " + std::to_string(bytes) + " bytes, its storage of " +
                      std::to_string(ref.storage_numel) + " " + ref.dtype + " needs " + std::to_string(expected),
                  in_file(file_));
    at::Tensor storage = at::empty({ref.storage_numel}, at::TensorOptions().dtype(scalar_type(ref.dtype)));
    if (bytes > 0) std::memcpy(storage.data_ptr(), data.get(), bytes);
    return storage;
  }

  caffe2::serialize::PyTorchStreamReader& zip_;
  const fs::path& file_;
  std::map<std::string, at::Tensor> storages_;
};

bool holds_tensors(const pk::Value& dict) {
  for (const auto& [key, value] : dict.entries)
    if (value->kind == pk::Value::Kind::tensor) return true;
  return false;
}

std::string key_text(const pk::Value& key) {
  return key.kind == pk::Value::Kind::string ? key.text : std::string("<") + pk::kind_name(key.kind) + " key>";
}

}  // namespace

CheckpointFileKind checkpoint_file_kind(const fs::path& file) {
  try {
    caffe2::serialize::PyTorchStreamReader zip(file.string());
    if (zip.hasRecord("constants.pkl")) return CheckpointFileKind::psa_archive;
    if (zip.hasRecord("data.pkl")) return CheckpointFileKind::torch_save;
  } catch (const c10::Error&) {
  }
  return CheckpointFileKind::other;
}

TorchSaveStateDict read_torch_save_state_dict(const fs::path& file) {
  auto zip = open_zip(file);
  if (zip->hasRecord("constants.pkl"))
    throw Error("a libtorch archive (psa-ssl's own format), not a torch.save file", in_file(file));
  if (!zip->hasRecord("data.pkl")) throw Error("zip file without a data.pkl record: not written by torch.save", in_file(file));
  if (zip->hasRecord("byteorder")) {
    auto [data, size] = zip->getRecord("byteorder");
    if (std::string(static_cast<const char*>(data.get()), size) != "little")
      throw Error("big-endian torch.save file; re-save it on a little-endian machine", in_file(file));
  }
  pk::Document doc;
  try {
    auto [data, size] = zip->getRecord("data.pkl");
    doc = pk::parse_torch_pickle(std::string_view(static_cast<const char*>(data.get()), size));
  } catch (const c10::Error& e) {
    throw Error("cannot read data.pkl: " + std::string(e.what_without_backtrace()).substr(0, 160), in_file(file));
  } catch (const Error& e) {
    throw Error("data.pkl: " + e.message(), in_file(file));
  }
  const pk::Value& root = doc.root();
  if (root.kind != pk::Value::Kind::dict)
    throw Error(std::string("holds a ") + pk::kind_name(root.kind) + ", not a dict of tensors (a state_dict)", in_file(file));

  TorchSaveStateDict out;
  const pk::Value* state = nullptr;
  if (holds_tensors(root)) {
    state = &root;
  } else {
    for (const char* key : {"model", "state_dict", "model_state", "net", "network"}) {
      const pk::Value* v = root.find(key);
      if (v != nullptr && v->kind == pk::Value::Kind::dict && holds_tensors(*v)) {
        state = v;
        out.wrapper = key;
        break;
      }
    }
  }
  if (state == nullptr) {
    std::string keys;
    for (const auto& [k, v] : root.entries) keys += (keys.empty() ? "" : ", ") + key_text(*k) + " (" + pk::kind_name(v->kind) + ")";
    throw Error("no state_dict inside: the top-level dict holds no tensors and no 'model'/'state_dict' dict of tensors; its keys: " +
                    (keys.empty() ? std::string("none") : keys.substr(0, 400)),
                in_file(file));
  }
  for (const auto& [k, v] : root.entries)
    if (state != &root && v != state) out.skipped.push_back(key_text(*k));
  StorageReader storages(*zip, file);
  for (const auto& [k, v] : state->entries) {
    const std::string name = key_text(*k);
    if (v->kind != pk::Value::Kind::tensor) {
      out.skipped.push_back(name);
      continue;
    }
    out.tensors.push_back({name, storages.tensor(v->tensor, name)});
  }
  return out;
}

void write_torch_save_state_dict(const TensorList& tensors, const std::string& wrapper, const fs::path& file) {
  c10::Dict<std::string, at::Tensor> dict;
  for (const NamedTensor& t : tensors) {
    if (dict.contains(t.name)) throw Error("state_dict key '" + t.name + "' appears twice", in_file(file));
    dict.insert(t.name, t.value.detach().to(at::kCPU).contiguous());
  }
  std::vector<char> bytes;
  if (wrapper.empty()) {
    bytes = torch::jit::pickle_save(dict);
  } else {
    c10::impl::GenericDict outer(c10::StringType::get(), c10::AnyType::get());
    outer.insert(wrapper, dict);
    bytes = torch::jit::pickle_save(outer);
  }
  write_file_atomic(file, bytes.data(), bytes.size());
}

}  // namespace psa::trainer::interop
