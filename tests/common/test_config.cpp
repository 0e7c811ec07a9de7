#include <gtest/gtest.h>

#include "psa/common/config.hpp"
#include "psa/common/error.hpp"
#include "test_support.hpp"

namespace {
struct Demo {
  double eps = 0.25;             // metres
  int min_cluster_size = 20;     // points
  bool verbose = false;
  std::string method = "eom";
  std::vector<double> probs{0.6, 0.2, 0.2};
};

psa::config::Params bind(Demo& d) {
  psa::config::Params p;
  p.add("eps", &d.eps, "selection epsilon, m")
      .add("min_cluster_size", &d.min_cluster_size, "points")
      .add("verbose", &d.verbose, "log more")
      .add_choice("method", &d.method, {"eom", "leaf"}, "selection method")
      .add("lidar.probs", &d.probs, "sampling probabilities");
  return p;
}
}  // namespace

TEST(Config, YamlNestedKeysAndOverrides) {
  auto t = psa::config::Tree::from_yaml_string("cluster:\n  eps: 0.3\n  method: leaf\nprobs: [1, 2]\n", "test.yaml");
  EXPECT_EQ(*t.get("cluster.eps"), "0.3");
  EXPECT_EQ(*t.get("probs"), "[1, 2]");
  t.apply_overrides({"cluster.eps=0.2", "cluster.min_cluster_size=30"});
  Demo d;
  bind(d).apply(t, "cluster.");
  EXPECT_DOUBLE_EQ(d.eps, 0.2);
  EXPECT_EQ(d.min_cluster_size, 30);
  EXPECT_EQ(d.method, "leaf");
}

TEST(Config, UnknownKeyListsValidKeys) {
  auto t = psa::config::Tree::from_yaml_string("epss: 0.3\n", "my.yaml");
  Demo d;
  try {
    bind(d).apply(t);
    FAIL();
  } catch (const psa::UsageError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("unknown config key 'epss' (from my.yaml)"), std::string::npos) << m;
    EXPECT_NE(m.find("min_cluster_size"), std::string::npos) << m;
  }
}

TEST(Config, BadValuesNameKeyAndSource) {
  Demo d;
  psa::config::Tree t;
  t.set("min_cluster_size", "twenty");
  try {
    bind(d).apply(t);
    FAIL();
  } catch (const psa::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("'min_cluster_size' = 'twenty' (from --set)"), std::string::npos) << e.what();
  }
  psa::config::Tree c;
  c.set("method", "best");
  EXPECT_THROW(bind(d).apply(c), psa::UsageError);
  EXPECT_THROW(t.apply_overrides({"novalue"}), psa::UsageError);
  EXPECT_THROW(t.apply_overrides({"=3"}), psa::UsageError);
}

TEST(Config, InvalidYamlNamesFileAndLine) {
  try {
    psa::config::Tree::from_yaml_string("a: 1\nb: [1, 2\n", "broken.yaml");
    FAIL();
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.yaml"), std::string::npos) << e.what();
  }
  EXPECT_THROW(psa::config::Tree::from_yaml_string("- 1\n- 2\n", "list.yaml"), psa::Error);
  EXPECT_THROW(psa::config::Tree::from_yaml_file("/nonexistent.yaml"), psa::Error);
}

TEST(Config, ToYamlRoundTrips) {
  Demo d;
  d.eps = 0.125;
  d.probs = {0.5, 0.5};
  auto p = bind(d);
  const std::string y = p.to_yaml();
  Demo e;
  bind(e).apply(psa::config::Tree::from_yaml_string(y, "dump"));
  EXPECT_DOUBLE_EQ(e.eps, 0.125);
  EXPECT_EQ(e.probs, (std::vector<double>{0.5, 0.5}));
  EXPECT_NE(p.describe().find("eps: 0.125  # selection epsilon, m"), std::string::npos) << p.describe();
}

TEST(Config, CheckUnknownAcrossSections) {
  Demo a, b;
  auto pa = bind(a), pb = bind(b);
  auto t = psa::config::Tree::from_yaml_string("ground:\n  eps: 1\ncluster:\n  eps: 2\n", "x");
  EXPECT_NO_THROW(psa::config::Params::check_unknown(t, {{"ground.", &pa}, {"cluster.", &pb}}));
  t.set("boxes.eps", "3");
  EXPECT_THROW(psa::config::Params::check_unknown(t, {{"ground.", &pa}, {"cluster.", &pb}}), psa::UsageError);
}

TEST(Config, ApplySections) {
  Demo a, b;
  std::vector<std::pair<std::string, psa::config::Params>> sections;
  sections.emplace_back("ground.", bind(a));
  sections.emplace_back("cluster.", bind(b));
  auto t = psa::config::Tree::from_yaml_string("ground:\n  eps: 1\ncluster:\n  eps: 2\n", "x");
  psa::config::Params::apply_sections(t, sections);
  EXPECT_DOUBLE_EQ(a.eps, 1);
  EXPECT_DOUBLE_EQ(b.eps, 2);
  t.set("boxes.eps", "3");
  EXPECT_THROW(psa::config::Params::apply_sections(t, sections), psa::UsageError);
}
