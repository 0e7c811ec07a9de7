#include "fuzz_support.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <system_error>
#include <typeinfo>

#include "psa/common/error.hpp"

namespace psa::fuzz {

namespace {

std::map<std::string, TargetBody>& registry() {
  static std::map<std::string, TargetBody> targets;
  return targets;
}

// Removes the scratch directory when the process exits normally (libFuzzer exits through exit() too).
struct ScratchDir {
  std::filesystem::path path;
  ScratchDir() {
    path = std::filesystem::temp_directory_path() / ("psa-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

}  // namespace

bool register_target(const std::string& name, TargetBody body) {
  registry()[name] = body;
  return true;
}

const std::map<std::string, TargetBody>& registered_targets() { return registry(); }

const std::filesystem::path& scratch_dir() {
  static ScratchDir dir;
  return dir.path;
}

std::filesystem::path write_scratch(const std::string& name, std::string_view bytes) {
  const auto path = scratch_dir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz harness: cannot write scratch file %s\n", path.c_str());
    std::abort();  // a harness failure, not a finding: stop loudly rather than fuzz nothing
  }
  return path;
}

void expect_clean_rejection(const std::function<void()>& parse) {
  try {
    parse();
  } catch (const psa::Error&) {
    // Malformed input reported the documented way.
  }
#ifdef PSA_FUZZ_LIBFUZZER
  catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: unexpected %s: %s\n", typeid(e).name(), e.what());
    std::abort();
  }
#endif
}

}  // namespace psa::fuzz
