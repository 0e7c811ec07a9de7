#include "psa/data/torch_pickle.hpp"

#include <cstdio>
#include <cstring>
#include <limits>
#include <unordered_map>

#include "psa/common/error.hpp"

namespace psa::data::pickle {

namespace {

using Kind = Value::Kind;

struct StorageType {
  const char* global;  // torch.<Type>Storage
  const char* dtype;
  std::int64_t bytes;
};

constexpr StorageType kStorageTypes[] = {
    {"torch.FloatStorage", "float32", 4}, {"torch.DoubleStorage", "float64", 8}, {"torch.HalfStorage", "float16", 2},
    {"torch.BFloat16Storage", "bfloat16", 2}, {"torch.LongStorage", "int64", 8}, {"torch.IntStorage", "int32", 4},
    {"torch.ShortStorage", "int16", 2}, {"torch.CharStorage", "int8", 1}, {"torch.ByteStorage", "uint8", 1},
    {"torch.BoolStorage", "bool", 1},
};

// The opcode interpreter: a value stack, a stack of MARK positions and the memo, over values owned by `values`.
class Parser {
 public:
  Parser(std::string_view bytes, std::deque<Value>& values) : bytes_(bytes), values_(values) {}

  const Value* run() {
    while (true) {
      if (pos_ >= bytes_.size()) fail("stream ends before its STOP opcode");
      opcode_at_ = pos_;
      opcode_ = static_cast<unsigned char>(bytes_[pos_++]);
      if (opcode_ == '.') break;
      step();
    }
    if (stack_.size() != 1) fail("STOP with " + std::to_string(stack_.size()) + " values on the stack (expected 1)");
    return stack_.back();
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    char op[8];
    std::snprintf(op, sizeof op, "0x%02x", opcode_);
    throw Error("pickle stream: " + what + " (opcode " + op + " at byte " + std::to_string(opcode_at_) + ")");
  }

  // --- reading the stream ---
  std::string_view take(std::uint64_t n) {
    if (n > bytes_.size() - pos_) fail("needs " + std::to_string(n) + " bytes, " + std::to_string(bytes_.size() - pos_) + " left");
    std::string_view out = bytes_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  std::uint64_t unsigned_le(int n) {
    const std::string_view b = take(static_cast<std::uint64_t>(n));
    std::uint64_t v = 0;
    for (int i = n - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[static_cast<std::size_t>(i)]);
    return v;
  }
  std::string_view line() {
    const std::size_t end = bytes_.find('\n', pos_);
    if (end == std::string_view::npos) fail("text argument without a newline");
    std::string_view out = bytes_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return out;
  }
  std::uint64_t decimal(std::string_view text) {
    if (text.empty() || text.size() > 18) fail("bad decimal argument '" + std::string(text.substr(0, 20)) + "'");
    std::uint64_t v = 0;
    for (char c : text) {
      if (c < '0' || c > '9') fail("bad decimal argument '" + std::string(text.substr(0, 20)) + "'");
      v = v * 10 + static_cast<std::uint64_t>(c - '0');
    }
    return v;
  }

  // --- the stack ---
  Value* make(Kind kind) {
    values_.emplace_back();
    values_.back().kind = kind;
    return &values_.back();
  }
  void push(const Value* v) { stack_.push_back(v); }
  const Value* pop() {
    if (stack_.size() <= floor()) fail("pops from an empty stack");
    const Value* v = stack_.back();
    stack_.pop_back();
    return v;
  }
  const Value* top() {
    if (stack_.size() <= floor()) fail("reads an empty stack");
    return stack_.back();
  }
  std::size_t floor() const { return marks_.empty() ? 0 : marks_.back(); }
  // The values above the newest MARK, which is removed.
  std::vector<const Value*> pop_to_mark() {
    if (marks_.empty()) fail("needs a MARK");
    const std::size_t mark = marks_.back();
    marks_.pop_back();
    std::vector<const Value*> out(stack_.begin() + static_cast<std::ptrdiff_t>(mark), stack_.end());
    stack_.resize(mark);
    return out;
  }
  // Containers on the stack are mutated in place (APPEND, SETITEM): the memo may hold the same value.
  Value* mutable_top(Kind kind, const char* what) {
    const Value* v = top();
    if (v->kind != kind) fail(std::string(what) + " on a " + kind_name(v->kind) + ", not a " + kind_name(kind));
    return const_cast<Value*>(v);
  }
  void set_items(Value* dict, const std::vector<const Value*>& kv) {
    if (kv.size() % 2 != 0) fail("odd number of values for dict items");
    for (std::size_t i = 0; i < kv.size(); i += 2) dict->entries.emplace_back(kv[i], kv[i + 1]);
  }
  const Value* tuple_of(std::vector<const Value*> items) {
    Value* t = make(Kind::tuple);
    t->items = std::move(items);
    return t;
  }
  const Value* string_value(Kind kind, std::string_view text) {
    Value* v = make(kind);
    v->text = std::string(text);
    return v;
  }
  const Value* integer(std::int64_t i) {
    Value* v = make(Kind::integer);
    v->integer = i;
    return v;
  }
  const Value* global(std::string module, std::string name) { return string_value(Kind::global, module + "." + name); }

  // --- memo ---
  void memo_put(std::uint64_t index) { memo_[index] = top(); }
  void memo_get(std::uint64_t index) {
    const auto it = memo_.find(index);
    if (it == memo_.end()) fail("memo entry " + std::to_string(index) + " was never stored");
    push(it->second);
  }

  // --- objects the stream reconstructs ---
  const Value* persistent_load(const Value* pid) {
    if (pid->kind != Kind::tuple || pid->items.size() < 5 || pid->items[0]->kind != Kind::string || pid->items[0]->text != "storage")
      fail("persistent id is not a ('storage', type, key, location, numel) tuple");
    const Value* type = pid->items[1];
    const Value* key = pid->items[2];
    const Value* numel = pid->items[4];
    if (type->kind != Kind::global || (key->kind != Kind::string) || numel->kind != Kind::integer || numel->integer < 0)
      fail("malformed storage persistent id");
    Value* storage = make(Kind::storage);
    for (const StorageType& t : kStorageTypes)
      if (type->text == t.global) storage->tensor.dtype = t.dtype;
    if (storage->tensor.dtype.empty()) fail("storage type '" + type->text + "' is not supported");
    storage->tensor.storage_key = key->text;
    storage->tensor.storage_numel = numel->integer;
    return storage;
  }

  std::vector<std::int64_t> int_tuple(const Value* v, const char* what) {
    if (v->kind != Kind::tuple) fail(std::string(what) + " is not a tuple");
    std::vector<std::int64_t> out;
    for (const Value* item : v->items) {
      if (item->kind != Kind::integer || item->integer < 0) fail(std::string(what) + " holds a negative or non-integer entry");
      out.push_back(item->integer);
    }
    return out;
  }

  // _rebuild_tensor_v2(storage, storage_offset, size, stride, requires_grad, backward_hooks[, metadata]).
  const Value* rebuild_tensor(const Value* args) {
    if (args->kind != Kind::tuple || args->items.size() < 4) fail("tensor rebuild needs (storage, offset, size, stride, ...)");
    const Value* storage = args->items[0];
    const Value* offset = args->items[1];
    if (storage->kind != Kind::storage) fail(std::string("tensor rebuild from a ") + kind_name(storage->kind) + ", not a storage");
    if (offset->kind != Kind::integer || offset->integer < 0) fail("tensor rebuild with a bad storage offset");
    Value* tensor = make(Kind::tensor);
    tensor->tensor = storage->tensor;
    tensor->tensor.offset = offset->integer;
    tensor->tensor.size = int_tuple(args->items[2], "tensor size");
    tensor->tensor.stride = int_tuple(args->items[3], "tensor stride");
    const TensorRef& t = tensor->tensor;
    if (t.size.size() != t.stride.size())
      fail("tensor size has " + std::to_string(t.size.size()) + " dimensions, stride " + std::to_string(t.stride.size()));
    // The last element read must lie inside the storage (an empty tensor reads nothing).
    std::int64_t last = t.offset;
    bool empty = false;
    constexpr std::int64_t kLimit = std::numeric_limits<std::int64_t>::max() / 4;
    for (std::size_t d = 0; d < t.size.size(); ++d) {
      if (t.size[d] == 0) empty = true;
      if (t.size[d] > kLimit || t.stride[d] > kLimit) fail("tensor size or stride out of range");
      if (t.size[d] > 0 && t.stride[d] > 0 && t.size[d] - 1 > (kLimit - last) / t.stride[d]) fail("tensor extent overflows");
      if (t.size[d] > 0) last += (t.size[d] - 1) * t.stride[d];
    }
    if (!empty && last >= t.storage_numel)
      fail("tensor reads element " + std::to_string(last) + " of a storage of " + std::to_string(t.storage_numel));
    return tensor;
  }

  const Value* reduce(const Value* callable, const Value* args) {
    if (callable->kind == Kind::global) {
      const std::string& name = callable->text;
      if (name == "torch._utils._rebuild_tensor_v2" || name == "torch._utils._rebuild_tensor") return rebuild_tensor(args);
      // libtorch's pickler tags typed containers: restore_type_tag(dict, "Dict[str, Tensor]"), build_intlist([...]).
      if (name == "torch.jit._pickle.restore_type_tag" || name.rfind("torch.jit._pickle.build_", 0) == 0) {
        if (args->kind != Kind::tuple || args->items.empty()) fail(name + " without arguments");
        return args->items[0];
      }
      if (name == "torch._utils._rebuild_parameter" || name == "torch._utils._rebuild_parameter_with_state") {
        if (args->kind != Kind::tuple || args->items.empty()) fail("parameter rebuild without arguments");
        return args->items[0];
      }
      if (name == "collections.OrderedDict") {
        Value* dict = make(Kind::dict);
        if (args->kind == Kind::tuple && !args->items.empty() && args->items[0]->kind == Kind::list)
          for (const Value* pair : args->items[0]->items) {
            if (pair->kind != Kind::tuple || pair->items.size() != 2) fail("OrderedDict item is not a pair");
            dict->entries.emplace_back(pair->items[0], pair->items[1]);
          }
        return dict;
      }
    }
    Value* object = make(Kind::object);
    object->text = callable->kind == Kind::global ? callable->text : std::string("?");
    if (args->kind == Kind::tuple) object->items = args->items;
    return object;
  }

  void step() {
    if (!stack_opcode() && !scalar_opcode() && !container_opcode() && !object_opcode()) fail("opcode not supported");
  }

  // Framing, MARK, POP, DUP and the memo.
  bool stack_opcode() {
    switch (opcode_) {
      case 0x80: take(1); return true;  // PROTO
      case 0x95: take(8); return true;  // FRAME
      case '(': marks_.push_back(stack_.size()); return true;
      case '0': pop(); return true;
      case '1': pop_to_mark(); return true;
      case '2': push(top()); return true;
      case 'q': memo_put(unsigned_le(1)); return true;
      case 'r': memo_put(unsigned_le(4)); return true;
      case 'p': memo_put(decimal(line())); return true;
      case 0x94: memo_put(memo_.size()); return true;  // MEMOIZE
      case 'h': memo_get(unsigned_le(1)); return true;
      case 'j': memo_get(unsigned_le(4)); return true;
      case 'g': memo_get(decimal(line())); return true;
      default: return false;
    }
  }

  // None, booleans, integers, floats, strings and bytes.
  bool scalar_opcode() {
    switch (opcode_) {
      case 'N': push(make(Kind::none)); return true;
      case 0x88:
      case 0x89: {
        Value* b = make(Kind::boolean);
        b->boolean = opcode_ == 0x88;
        push(b);
        return true;
      }
      case 'J': push(integer(static_cast<std::int32_t>(static_cast<std::uint32_t>(unsigned_le(4))))); return true;
      case 'K': push(integer(static_cast<std::int64_t>(unsigned_le(1)))); return true;
      case 'M': push(integer(static_cast<std::int64_t>(unsigned_le(2)))); return true;
      case 0x8a:
      case 0x8b: push(integer(long_integer(unsigned_le(opcode_ == 0x8a ? 1 : 4)))); return true;  // LONG1, LONG4
      case 'I': {  // INT as text
        const std::string_view t = line();
        const bool negative = !t.empty() && t[0] == '-';
        const std::int64_t v = static_cast<std::int64_t>(decimal(negative ? t.substr(1) : t));
        push(integer(negative ? -v : v));
        return true;
      }
      case 'G': {  // BINFLOAT, big-endian
        std::uint64_t bits = 0;
        for (char c : take(8)) bits = (bits << 8) | static_cast<unsigned char>(c);
        Value* f = make(Kind::floating);
        std::memcpy(&f->floating, &bits, sizeof bits);
        push(f);
        return true;
      }
      case 'X':
      case 'T': push(string_value(Kind::string, take(unsigned_le(4)))); return true;
      case 0x8c:
      case 'U': push(string_value(Kind::string, take(unsigned_le(1)))); return true;
      case 0x8d: push(string_value(Kind::string, take(unsigned_le(8)))); return true;
      case 'B': push(string_value(Kind::bytes, take(unsigned_le(4)))); return true;
      case 'C': push(string_value(Kind::bytes, take(unsigned_le(1)))); return true;
      case 0x8e: push(string_value(Kind::bytes, take(unsigned_le(8)))); return true;
      default: return false;
    }
  }

  // A little-endian two's-complement integer of n bytes (LONG1 / LONG4).
  std::int64_t long_integer(std::uint64_t n) {
    if (n > 8) fail("integer of " + std::to_string(n) + " bytes does not fit 64 bits");
    std::uint64_t v = n == 0 ? 0 : unsigned_le(static_cast<int>(n));
    if (n > 0 && n < 8 && (v >> (8 * n - 1)) & 1) v |= ~std::uint64_t{0} << (8 * n);
    return static_cast<std::int64_t>(v);
  }

  // Tuples, lists (sets are kept as lists) and dicts.
  bool container_opcode() {
    switch (opcode_) {
      case ')': push(tuple_of({})); return true;
      case 't': push(tuple_of(pop_to_mark())); return true;
      case 0x85:
      case 0x86:
      case 0x87: {  // TUPLE1-3
        const std::size_t n = static_cast<std::size_t>(opcode_ - 0x84);
        if (stack_.size() < floor() + n) fail("tuple of " + std::to_string(n) + " from a shorter stack");
        std::vector<const Value*> items(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
        stack_.resize(stack_.size() - n);
        push(tuple_of(std::move(items)));
        return true;
      }
      case ']':
      case 0x8f: push(make(Kind::list)); return true;  // EMPTY_LIST, EMPTY_SET
      case 'l':
      case 0x91: {  // LIST, FROZENSET
        Value* list = make(Kind::list);
        list->items = pop_to_mark();
        push(list);
        return true;
      }
      case 'a': {
        const Value* item = pop();
        mutable_top(Kind::list, "APPEND")->items.push_back(item);
        return true;
      }
      case 'e':
      case 0x90: {  // APPENDS, ADDITEMS
        std::vector<const Value*> items = pop_to_mark();
        Value* list = mutable_top(Kind::list, "APPENDS");
        list->items.insert(list->items.end(), items.begin(), items.end());
        return true;
      }
      case '}': push(make(Kind::dict)); return true;
      case 'd': {
        Value* dict = make(Kind::dict);
        set_items(dict, pop_to_mark());
        push(dict);
        return true;
      }
      case 's': {
        const Value* value = pop();
        const Value* key = pop();
        set_items(mutable_top(Kind::dict, "SETITEM"), {key, value});
        return true;
      }
      case 'u': {
        std::vector<const Value*> kv = pop_to_mark();
        set_items(mutable_top(Kind::dict, "SETITEMS"), kv);
        return true;
      }
      default: return false;
    }
  }

  // Globals, persistent storages and the objects built from them.
  bool object_opcode() {
    switch (opcode_) {
      case 'c': {
        std::string module(line());
        std::string name(line());
        push(global(std::move(module), std::move(name)));
        return true;
      }
      case 0x93: {  // STACK_GLOBAL
        const Value* name = pop();
        const Value* module = pop();
        if (name->kind != Kind::string || module->kind != Kind::string) fail("STACK_GLOBAL needs two strings");
        push(global(module->text, name->text));
        return true;
      }
      case 'Q': push(persistent_load(pop())); return true;
      case 'R': {
        const Value* args = pop();
        const Value* callable = pop();
        push(reduce(callable, args));
        return true;
      }
      case 'b': pop(); top(); return true;  // BUILD: object state (an OrderedDict's _metadata) is not needed
      case 0x81: {                          // NEWOBJ
        const Value* args = pop();
        const Value* cls = pop();
        push(reduce(cls, args->kind == Kind::tuple ? args : tuple_of({})));
        return true;
      }
      case 0x92: {  // NEWOBJ_EX
        pop();
        const Value* args = pop();
        const Value* cls = pop();
        push(reduce(cls, args));
        return true;
      }
      default: return false;
    }
  }

  std::string_view bytes_;
  std::deque<Value>& values_;
  std::size_t pos_ = 0, opcode_at_ = 0;
  unsigned opcode_ = 0;
  std::vector<const Value*> stack_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::uint64_t, const Value*> memo_;
};

}  // namespace

std::int64_t dtype_size(std::string_view dtype) {
  for (const StorageType& t : kStorageTypes)
    if (dtype == t.dtype) return t.bytes;
  return 0;
}

const Value* Value::find(std::string_view key) const {
  for (const auto& [k, v] : entries)
    if (k->kind == Kind::string && k->text == key) return v;
  return nullptr;
}

const char* kind_name(Value::Kind kind) {
  switch (kind) {
    case Kind::none: return "None";
    case Kind::boolean: return "bool";
    case Kind::integer: return "int";
    case Kind::floating: return "float";
    case Kind::string: return "str";
    case Kind::bytes: return "bytes";
    case Kind::tuple: return "tuple";
    case Kind::list: return "list";
    case Kind::dict: return "dict";
    case Kind::global: return "global";
    case Kind::storage: return "storage";
    case Kind::tensor: return "tensor";
    case Kind::object: return "object";
  }
  return "?";
}

Document parse_torch_pickle(std::string_view bytes) {
  Document doc;
  doc.root_ = Parser(bytes, *doc.values_).run();
  return doc;
}

}  // namespace psa::data::pickle
