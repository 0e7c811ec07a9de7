// Configuration YAML: Tree parsing, then binding to fields of every supported type, as the tools do.
// The first line of the input may be "--set key=value;key=value" to drive apply_overrides too.
#include <vector>

#include "fuzz_target.hpp"
#include "psa/common/config.hpp"

PSA_FUZZ_TARGET(config_yaml) {
  std::string_view yaml = input;
  std::vector<std::string> overrides;
  if (yaml.starts_with("--set ")) {
    const auto eol = yaml.find('\n');
    std::string_view line = yaml.substr(6, eol == std::string_view::npos ? std::string_view::npos : eol - 6);
    for (std::size_t start = 0; start <= line.size();) {
      const auto semi = std::min(line.find(';', start), line.size());
      overrides.emplace_back(line.substr(start, semi - start));
      start = semi + 1;
    }
    yaml = eol == std::string_view::npos ? std::string_view() : yaml.substr(eol + 1);
  }
  psa::fuzz::expect_clean_rejection([&] {
    auto tree = psa::config::Tree::from_yaml_string(yaml, "fuzz.yaml");
    tree.apply_overrides(overrides);
    double d = 0;
    float f = 0;
    int i = 0;
    std::int64_t i64 = 0;
    std::uint64_t u64 = 0;
    bool b = false;
    std::string s, choice = "a";
    std::vector<double> vd;
    std::vector<int> vi;
    psa::config::Params params;
    params.add("d", &d, "double").add("f", &f, "float").add("i", &i, "int").add("i64", &i64, "int64");
    params.add("u64", &u64, "uint64").add("b", &b, "bool").add("s", &s, "string");
    params.add("vd", &vd, "doubles").add("vi", &vi, "ints").add_choice("c", &choice, {"a", "b"}, "choice");
    psa::config::Params second = params;
    psa::config::Params::apply_sections(tree, {{"x.", params}, {"y.", second}});
    (void)params.to_yaml();
    (void)params.describe();
    // The resolved values print back as YAML that parses as a configuration again.
    (void)psa::config::Tree::from_yaml_string(params.to_yaml(), "resolved");
  });
}
