#pragma once
// Shared helpers for the GoogleTest suites: locating ../shared and the built tools, temp dirs.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <optional>
#include <string>

namespace psa::test {

// ../shared from the project root (or $PSA_SHARED_DIR); nullopt when absent.
std::optional<std::filesystem::path> shared_dir();
// A file under ../shared/data/real, or nullopt when that file is absent.
std::optional<std::filesystem::path> real_frame(const std::string& name);
// Folder of the built tool binaries ($PSA_BIN_DIR, set by CTest), for end-to-end tests.
std::filesystem::path bin_dir();
// Full path of a built tool, e.g. tool("psa-inspect").
std::string tool(const std::string& name);

// A fresh directory under the system temp dir, removed at destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// Runs a shell command, capturing stdout and stderr; returns the exit code.
struct CommandResult {
  int exit_code = -1;
  std::string out, err;
};
CommandResult run_command(const std::string& command);

void write_bytes(const std::filesystem::path& p, const std::string& bytes);
std::string read_bytes(const std::filesystem::path& p);
// Every regular file under `dir` (relative path -> contents); empty when `dir` does not exist.
std::map<std::string, std::string> read_tree(const std::filesystem::path& dir);

}  // namespace psa::test

// Skips the current test with a clear message when a real frame is missing.
#define PSA_REQUIRE_REAL_FRAME(var, name)                                                  \
  auto var##_opt = ::psa::test::real_frame(name);                                          \
  if (!var##_opt) GTEST_SKIP() << "real frame " << (name) << " not found under ../shared/data/real"; \
  const std::filesystem::path var = *var##_opt
