#pragma once
// The pickle stream inside a torch.save file (its `data.pkl` record), parsed into a value tree without Python
// and without libtorch, so that checkpoints written by PyTorch (SegContrast, DepthContrast, OpenPCDet, our own
// psa-export) can be read by the trainer and fuzzed like every other reader of outside input.
//
// Covered: pickle protocols 2-5 as torch.save writes them (dicts, OrderedDicts, lists, tuples, numbers, strings,
// globals), tensors rebuilt by torch._utils._rebuild_tensor_v2 / _rebuild_tensor / _rebuild_parameter over
// persistent storages ('storage', torch.<Type>Storage, key, location, numel), and the type tags libtorch's own
// pickler wraps around typed containers (torch.jit._pickle.restore_type_tag / build_*list). Any other reduced or constructed
// object (argparse.Namespace, numpy scalars) becomes an opaque `object` that can be skipped. Storage bytes are
// not part of the stream: each storage names its record `data/<key>` in the zip file.
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace psa::data::pickle {

// A tensor (or a bare storage) as the stream describes it: where its elements live and how they are laid out.
struct TensorRef {
  std::string storage_key;         // record data/<storage_key> of the zip file
  std::string dtype;               // "float32", "float64", "float16", "bfloat16", "int64", "int32", "int16", "int8", "uint8", "bool"
  std::int64_t storage_numel = 0;  // elements in the storage
  std::int64_t offset = 0;         // first element of the tensor in the storage
  std::vector<std::int64_t> size;  // tensor shape (empty = a scalar)
  std::vector<std::int64_t> stride;
};

struct Value {
  enum class Kind { none, boolean, integer, floating, string, bytes, tuple, list, dict, global, storage, tensor, object };
  Kind kind = Kind::none;
  bool boolean = false;
  std::int64_t integer = 0;
  double floating = 0;
  std::string text;                                    // string or bytes contents; "module.name" of a global or an object's class
  std::vector<const Value*> items;                              // tuple, list; an object's constructor arguments
  std::vector<std::pair<const Value*, const Value*>> entries;  // dict, in insertion order
  TensorRef tensor;                                             // storage or tensor

  // The entry whose key is the string `key`, or nullptr (dicts only).
  const Value* find(std::string_view key) const;
};

// Every value of one stream. Children are plain pointers into the document, so a stream that puts a container
// inside itself (pickle memo references allow it) is harmless and freeing never recurses.
class Document {
 public:
  const Value& root() const { return *root_; }

 private:
  friend Document parse_torch_pickle(std::string_view bytes);
  std::unique_ptr<std::deque<Value>> values_ = std::make_unique<std::deque<Value>>();
  const Value* root_ = nullptr;
};

// Bytes per element of a TensorRef dtype; 0 for an unknown name.
std::int64_t dtype_size(std::string_view dtype);

// Parses `bytes` (a whole pickle stream up to its STOP opcode). Throws psa::Error naming the byte offset and
// the opcode for a truncated or malformed stream, an opcode outside the covered set, or a tensor whose
// extent does not fit its storage.
Document parse_torch_pickle(std::string_view bytes);

// "dict", "tensor", ... for messages.
const char* kind_name(Value::Kind kind);

}  // namespace psa::data::pickle
