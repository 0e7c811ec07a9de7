#include "psa/common/cli.hpp"

#include <sched.h>

#include <cstdio>
#include <thread>

#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/common/version.hpp"

namespace psa::cli {

config::Tree CommonOptions::config_tree() const {
  config::Tree t;
  for (const auto& f : config_files) t.merge(config::Tree::from_yaml_file(f));
  t.apply_overrides(overrides);
  return t;
}

int CommonOptions::resolved_jobs() const { return jobs > 0 ? jobs : available_cpus(); }

int available_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0) {
    const int n = CPU_COUNT(&set);
    if (n > 0) return n;
  }
  const unsigned hc = std::thread::hardware_concurrency();
  return hc > 0 ? static_cast<int>(hc) : 1;
}

std::string version_string() { return std::string("psa-ssl ") + kVersion; }

void add_common_options(CLI::App& app, CommonOptions& opts, bool with_config, bool with_jobs) {
  app.set_version_flag("--version", version_string());
  if (with_jobs)
    app.add_option("-j,--jobs", opts.jobs, "Worker threads (0 = all CPUs available to this process)")
        ->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", opts.quiet, "No progress output; only warnings and errors");
  app.add_option("--log-level", opts.log_level, "trace, debug, info, warn, error or off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  if (with_config) {
    app.add_option("--config", opts.config_files, "YAML configuration file (repeatable; later files win)")
        ->check(CLI::ExistingFile);
    app.add_option("--set", opts.overrides, "Override one configuration key: key=value (repeatable)");
  }
}

int run(CLI::App& app, int argc, char** argv, CommonOptions& opts, const std::function<int()>& body) {
  const std::string tool = app.get_name();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with exit code 0 in CLI11; every real parse error is a usage error (2),
    // whatever CLI11's own code for it.
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    log::set_level(log::parse_level(opts.log_level));
    if (opts.quiet && log::level() < log::Level::warn) log::set_level(log::Level::warn);
    return body();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: error: %s\n", tool.c_str(), e.what());
    std::fprintf(stderr, "Run '%s --help' for the options.\n", tool.c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", tool.c_str(), e.what());
    return 1;
  }
}

}  // namespace psa::cli
