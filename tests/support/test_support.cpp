#include "test_support.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

namespace psa::test {
namespace fs = std::filesystem;

std::optional<fs::path> shared_dir() {
  if (const char* env = std::getenv("PSA_SHARED_DIR"); env && fs::is_directory(env)) return fs::path(env);
  if (fs::is_directory(PSA_DEFAULT_SHARED_DIR)) return fs::path(PSA_DEFAULT_SHARED_DIR);
  if (fs::is_directory("../shared")) return fs::absolute("../shared");
  return std::nullopt;
}

std::optional<fs::path> real_frame(const std::string& name) {
  auto s = shared_dir();
  if (!s) return std::nullopt;
  fs::path p = *s / "data" / "real" / name;
  if (!fs::exists(p)) return std::nullopt;
  return p;
}

fs::path bin_dir() {
  if (const char* env = std::getenv("PSA_BIN_DIR")) return env;
  return PSA_DEFAULT_BIN_DIR;
}

std::string tool(const std::string& name) { return (bin_dir() / name).string(); }

TempDir::TempDir() {
  std::random_device rd;
  for (int attempt = 0; attempt < 100; ++attempt) {
    fs::path p = fs::temp_directory_path() / ("psa-test-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
    std::error_code ec;
    if (fs::create_directory(p, ec)) {
      path_ = p;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary directory");
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

CommandResult run_command(const std::string& command) {
  TempDir tmp;
  const fs::path out = tmp / "stdout", err = tmp / "stderr";
  const std::string full = "(" + command + ") >" + out.string() + " 2>" + err.string() + " </dev/null";
  const int status = std::system(full.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  r.out = read_bytes(out);
  r.err = read_bytes(err);
  return r;
}

void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::map<std::string, std::string> read_tree(const fs::path& dir) {
  std::map<std::string, std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = read_bytes(e.path());
  return out;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace psa::test
