#pragma once
// Conventions shared by every psa-* tool (docs/cli.md):
//   --help, --version, --jobs N (0 = every CPU this process may use), --quiet, --log-level LEVEL,
//   --config FILE (repeatable, later files win) and --set key=value (repeatable, wins over files).
// Exit codes: 0 success, 1 runtime failure (bad input file, failed frames), 2 usage error.
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "psa/common/config.hpp"

namespace psa::cli {

struct CommonOptions {
  int jobs = 0;                           // worker threads; 0 = every CPU in this process's affinity mask
  bool quiet = false;                     // no progress output, warnings and errors only
  std::string log_level = "info";         // trace|debug|info|warn|error|off
  std::vector<std::string> config_files;  // YAML files merged in order
  std::vector<std::string> overrides;     // key=value pairs applied last

  // The merged configuration: files in order, then --set.
  config::Tree config_tree() const;
  // `jobs` resolved to a positive count.
  int resolved_jobs() const;
};

// Adds the shared options; `with_config` adds --config/--set, `with_jobs` adds --jobs.
void add_common_options(CLI::App& app, CommonOptions& opts, bool with_config = true, bool with_jobs = true);

// Parses argv, applies the log level, runs `body`, and maps exceptions to messages and exit codes:
// psa::UsageError -> 2, psa::Error and other exceptions -> 1. Messages go to stderr as "<tool>: error: ...".
int run(CLI::App& app, int argc, char** argv, CommonOptions& opts, const std::function<int()>& body);

// "psa-ssl 0.1.0"
std::string version_string();

// CPUs this process may run on (sched_getaffinity; respects Slurm/cgroup pinning).
int available_cpus();

}  // namespace psa::cli
