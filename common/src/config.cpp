#include "psa/common/config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <sstream>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::config {
namespace {

// Bounds on what one configuration may expand to. YAML aliases share nodes, so a few lines of anchors can
// describe an exponentially large tree ("billion laughs"); flattening it must stop with an error instead.
constexpr int kMaxDepth = 64;
constexpr std::size_t kMaxEntries = 100000;
constexpr std::size_t kMaxValueBytes = 1u << 20;

// Counts the nodes under a sequence before it is emitted, so an aliased list cannot blow up the emitter.
void count_nodes(const YAML::Node& node, const std::string& prefix, const std::string& source, int depth,
                 std::size_t& visited) {
  if (depth > kMaxDepth)
    throw Error("configuration nests deeper than " + std::to_string(kMaxDepth) + " levels at '" + prefix + "'",
                {source, ""});
  if (++visited > kMaxEntries)
    throw Error("configuration expands to more than " + std::to_string(kMaxEntries) + " entries (aliases?)",
                {source, ""});
  if (node.IsSequence() || node.IsMap())
    for (const auto& child : node) {
      if (node.IsMap()) {
        count_nodes(child.first, prefix, source, depth + 1, visited);
        count_nodes(child.second, prefix, source, depth + 1, visited);
      } else {
        count_nodes(child, prefix, source, depth + 1, visited);
      }
    }
}

void flatten(const YAML::Node& node, const std::string& prefix, const std::string& source,
             std::map<std::string, Entry>& out, int depth, std::size_t& visited) {
  if (depth > kMaxDepth)
    throw Error("configuration nests deeper than " + std::to_string(kMaxDepth) + " levels at '" + prefix + "'",
                {source, ""});
  if (++visited > kMaxEntries)
    throw Error("configuration expands to more than " + std::to_string(kMaxEntries) + " entries (aliases?)",
                {source, ""});
  if (node.IsMap()) {
    for (const auto& kv : node) {
      if (!kv.first.IsScalar())
        throw Error("configuration keys must be plain names; line " + std::to_string(kv.first.Mark().line + 1) +
                        (prefix.empty() ? std::string() : " (under '" + prefix + "')") + " has a " +
                        (kv.first.IsNull() ? "null" : "non-scalar") + " key",
                    {source, ""});
      const std::string key = kv.first.Scalar();
      flatten(kv.second, prefix.empty() ? key : prefix + "." + key, source, out, depth + 1, visited);
    }
  } else if (node.IsSequence()) {
    count_nodes(node, prefix, source, depth, visited);
    YAML::Emitter em;
    em << YAML::Flow << node;
    if (em.size() > kMaxValueBytes)
      throw Error("the list at '" + prefix + "' is longer than " + std::to_string(kMaxValueBytes) + " bytes",
                  {source, ""});
    out[prefix] = {em.c_str(), source};
  } else if (node.IsScalar()) {
    out[prefix] = {node.Scalar(), source};
  } else if (node.IsNull() && !prefix.empty()) {
    out[prefix] = {"", source};
  }
}

template <class T>
T parse_as(const std::string& key, const std::string& text, const std::string& source, const char* type) {
  try {
    const YAML::Node n = YAML::Load(text);
    return n.as<T>();
  } catch (const YAML::Exception&) {
    throw UsageError("config key '" + key + "' = '" + text + "' (from " + source + ") is not a valid " + type);
  }
}

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

}  // namespace

Tree Tree::from_yaml_string(std::string_view yaml, const std::string& source_name) {
  Tree t;
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw Error("invalid YAML at line " + std::to_string(e.mark.line + 1) + ": " + e.msg, {source_name, ""});
  }
  if (!root.IsNull() && !root.IsMap()) throw Error("a configuration must be a YAML mapping", {source_name, ""});
  std::size_t visited = 0;
  try {
    flatten(root, "", source_name, t.entries_, 0, visited);
  } catch (const YAML::Exception& e) {
    throw Error("malformed configuration at line " + std::to_string(e.mark.line + 1) + ": " + e.msg, {source_name, ""});
  }
  return t;
}

Tree Tree::from_yaml_file(const std::filesystem::path& path) {
  return from_yaml_string(read_file(path), path.string());
}

void Tree::merge(const Tree& other) {
  for (const auto& [k, e] : other.entries_) entries_[k] = e;
}

void Tree::set(const std::string& key, const std::string& value, const std::string& source) {
  if (key.empty()) throw UsageError("empty key in '" + key + "=" + value + "'");
  entries_[key] = {value, source};
}

void Tree::apply_overrides(const std::vector<std::string>& assignments) {
  for (const auto& a : assignments) {
    const auto eq = a.find('=');
    if (eq == std::string::npos || eq == 0)
      throw UsageError("--set expects key=value, got '" + a + "'");
    set(a.substr(0, eq), a.substr(eq + 1), "--set");
  }
}

std::optional<std::string> Tree::get(const std::string& key) const {
  auto it = entries_.find(key);
  if (it == entries_.end()) return std::nullopt;
  return it->second.value;
}

Params& Params::add_field(Field f) {
  for (const auto& g : fields_)
    if (g.key == f.key) throw std::logic_error("parameter key registered twice: " + f.key);
  fields_.push_back(std::move(f));
  return *this;
}

#define PSA_SCALAR_FIELD(T, TYPENAME)                                                             \
  Params& Params::add(const std::string& key, T* field, std::string help) {                      \
    return add_field({key, std::move(help),                                                       \
                      [key, field](const std::string& text, const std::string& src) {            \
                        *field = parse_as<T>(key, text, src, TYPENAME);                          \
                      },                                                                          \
                      [field] {                                                                   \
                        YAML::Emitter em;                                                         \
                        em << *field;                                                             \
                        return std::string(em.c_str());                                          \
                      }});                                                                        \
  }
PSA_SCALAR_FIELD(double, "number")
PSA_SCALAR_FIELD(float, "number")
PSA_SCALAR_FIELD(int, "integer")
PSA_SCALAR_FIELD(std::int64_t, "integer")
PSA_SCALAR_FIELD(std::uint64_t, "non-negative integer")
PSA_SCALAR_FIELD(bool, "boolean (true/false)")
#undef PSA_SCALAR_FIELD

Params& Params::add(const std::string& key, std::string* field, std::string help) {
  return add_field({key, std::move(help), [field](const std::string& text, const std::string&) { *field = text; },
                    [field] {
                      YAML::Emitter em;
                      em << *field;
                      return std::string(em.c_str());
                    }});
}

Params& Params::add(const std::string& key, std::vector<double>* field, std::string help) {
  return add_field({key, std::move(help),
                    [key, field](const std::string& text, const std::string& src) {
                      *field = parse_as<std::vector<double>>(key, text, src, "list of numbers");
                    },
                    [field] {
                      YAML::Emitter em;
                      em << YAML::Flow << *field;
                      return std::string(em.c_str());
                    }});
}

Params& Params::add(const std::string& key, std::vector<int>* field, std::string help) {
  return add_field({key, std::move(help),
                    [key, field](const std::string& text, const std::string& src) {
                      *field = parse_as<std::vector<int>>(key, text, src, "list of integers");
                    },
                    [field] {
                      YAML::Emitter em;
                      em << YAML::Flow << *field;
                      return std::string(em.c_str());
                    }});
}

Params& Params::add_choice(const std::string& key, std::string* field, std::vector<std::string> choices,
                           std::string help) {
  help += " (one of: " + join(choices) + ")";
  return add_field({key, std::move(help),
                    [key, field, choices](const std::string& text, const std::string& src) {
                      if (std::find(choices.begin(), choices.end(), text) == choices.end())
                        throw UsageError("config key '" + key + "' = '" + text + "' (from " + src +
                                         ") is not one of: " + join(choices));
                      *field = text;
                    },
                    [field] { return *field; }});
}

void Params::apply(const Tree& tree, const std::string& prefix) const {
  for (const auto& [k, e] : tree.entries()) {
    if (k.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string sub = k.substr(prefix.size());
    auto it = std::find_if(fields_.begin(), fields_.end(), [&](const Field& f) { return f.key == sub; });
    if (it == fields_.end())
      throw UsageError("unknown config key '" + k + "' (from " + e.source + "); valid keys: " + [&] {
        std::vector<std::string> ks;
        for (const auto& f : fields_) ks.push_back(prefix + f.key);
        return join(ks);
      }());
    it->parse(e.value, e.source);
  }
}

void Params::check_unknown(const Tree& tree, const std::vector<std::pair<std::string, const Params*>>& params) {
  for (const auto& [k, e] : tree.entries()) {
    bool claimed = false;
    for (const auto& [prefix, p] : params) {
      if (k.compare(0, prefix.size(), prefix) != 0) continue;
      const auto ks = p->keys();
      if (std::find(ks.begin(), ks.end(), k.substr(prefix.size())) != ks.end()) claimed = true;
    }
    if (!claimed) {
      std::vector<std::string> valid;
      for (const auto& [prefix, p] : params)
        for (const auto& key : p->keys()) valid.push_back(prefix + key);
      throw UsageError("unknown config key '" + k + "' (from " + e.source + "); valid keys: " + join(valid));
    }
  }
}

void Params::apply_sections(const Tree& tree, const std::vector<std::pair<std::string, Params>>& sections) {
  std::vector<std::pair<std::string, const Params*>> check;
  for (const auto& [prefix, p] : sections) check.emplace_back(prefix, &p);
  check_unknown(tree, check);
  for (const auto& [prefix, p] : sections) p.apply(tree, prefix);
}

std::vector<std::string> Params::keys() const {
  std::vector<std::string> out;
  for (const auto& f : fields_) out.push_back(f.key);
  return out;
}

std::string Params::to_yaml() const {
  // Nest by dots in registration order, then emit; each leaf's text is already valid YAML.
  // std::vector of the incomplete NodeT is allowed (C++17); std::pair<std::string, NodeT> is not, and clang's
  // libstdc++ checks reject it.
  struct NodeT {
    std::string name;
    std::vector<NodeT> children;
    std::string leaf;
    NodeT& child(const std::string& child_name) {
      for (auto& c : children)
        if (c.name == child_name) return c;
      children.push_back(NodeT{child_name, {}, {}});
      return children.back();
    }
  } root;
  for (const auto& f : fields_) {
    NodeT* cur = &root;
    std::stringstream ss(f.key);
    for (std::string part; std::getline(ss, part, '.');) cur = &cur->child(part);
    cur->leaf = f.print();
  }
  std::string out;
  std::function<void(const NodeT&, int)> emit = [&](const NodeT& n, int depth) {
    for (const auto& c : n.children) {
      out.append(static_cast<std::size_t>(2 * depth), ' ');
      out += c.name + ":";
      if (c.children.empty()) {
        out += " " + c.leaf + "\n";
      } else {
        out += "\n";
        emit(c, depth + 1);
      }
    }
  };
  emit(root, 0);
  return out;
}

std::string Params::describe() const {
  std::string out;
  for (const auto& f : fields_) out += f.key + ": " + f.print() + "  # " + f.help + "\n";
  return out;
}

}  // namespace psa::config
