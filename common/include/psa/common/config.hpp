#pragma once
// Configuration: YAML files flattened to dotted keys, `--set key=value` overrides on top, and a
// binding of those keys to the fields of plain parameter structs. Unknown keys are errors that list
// the valid ones, so a typo never silently falls back to a default.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace psa::config {

struct Entry {
  std::string value;   // scalar as text, or a sequence in YAML flow form ("[1, 2, 3]")
  std::string source;  // where it came from: a file path, "--set", or a preset name
};

class Tree {
 public:
  static Tree from_yaml_string(std::string_view yaml, const std::string& source_name);
  static Tree from_yaml_file(const std::filesystem::path& path);

  // Later values win. Merging keeps the source of each entry for error messages.
  void merge(const Tree& other);
  void set(const std::string& key, const std::string& value, const std::string& source = "--set");
  // Applies "key=value" strings; throws psa::UsageError on a missing '='.
  void apply_overrides(const std::vector<std::string>& assignments);

  std::optional<std::string> get(const std::string& key) const;
  bool contains(const std::string& key) const { return entries_.count(key) != 0; }
  const std::map<std::string, Entry>& entries() const { return entries_; }
  bool empty() const { return entries_.empty(); }

 private:
  std::map<std::string, Entry> entries_;
};

// Binds keys to fields. Each `add` registers one field with a help line; `apply` parses and assigns.
class Params {
 public:
  Params& add(const std::string& key, double* field, std::string help);
  Params& add(const std::string& key, float* field, std::string help);
  Params& add(const std::string& key, int* field, std::string help);
  Params& add(const std::string& key, std::int64_t* field, std::string help);
  Params& add(const std::string& key, std::uint64_t* field, std::string help);
  Params& add(const std::string& key, bool* field, std::string help);
  Params& add(const std::string& key, std::string* field, std::string help);
  Params& add(const std::string& key, std::vector<double>* field, std::string help);
  Params& add(const std::string& key, std::vector<int>* field, std::string help);
  // A string field restricted to `choices`.
  Params& add_choice(const std::string& key, std::string* field, std::vector<std::string> choices, std::string help);

  // Assigns every entry of `tree` whose key starts with `prefix` (e.g. "ground."), the prefix removed.
  // Entries under the prefix that match no field throw psa::UsageError listing the valid keys.
  void apply(const Tree& tree, const std::string& prefix = "") const;
  // Every key of `tree` must be claimed by one of `params` under its prefix; throws otherwise.
  static void check_unknown(const Tree& tree, const std::vector<std::pair<std::string, const Params*>>& params);

  // Applies `tree` to several sections, each under its key prefix (e.g. {"ground.", ...}); a key that no
  // section claims is a psa::UsageError listing every valid key.
  static void apply_sections(const Tree& tree, const std::vector<std::pair<std::string, Params>>& sections);

  std::vector<std::string> keys() const;
  // Current values as a YAML mapping (nested by dots), for logging the resolved configuration.
  std::string to_yaml() const;
  // "key: value  # help" lines, for --help-params style listings.
  std::string describe() const;

 private:
  struct Field {
    std::string key, help;
    std::function<void(const std::string& text, const std::string& source)> parse;
    std::function<std::string()> print;
  };
  Params& add_field(Field f);
  std::vector<Field> fields_;
};

}  // namespace psa::config
