#pragma once
// One macro, two builds. With PSA_FUZZ_LIBFUZZER (clang, -DPSA_FUZZ=ON) a target file is a libFuzzer
// entry point; in the normal build the same body is registered by name so test_fuzz_replay can feed it the
// seed corpus and every saved crasher (tests/fuzz/{corpus,regressions}/<name>/), keeping found bugs tested.
//
// Contract of a target body: any input is allowed to be rejected with psa::Error (that is the readers'
// documented way to say "malformed"); any other exception, crash or sanitizer report is a bug.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_support.hpp"

#ifdef PSA_FUZZ_LIBFUZZER
#define PSA_FUZZ_ENTRY(name)                                                           \
  extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) { \
    psa_fuzz_body_##name(std::string_view(reinterpret_cast<const char*>(data), size)); \
    return 0;                                                                          \
  }
#else
#define PSA_FUZZ_ENTRY(name) \
  [[maybe_unused]] static const bool psa_fuzz_registered_##name = ::psa::fuzz::register_target(#name, &psa_fuzz_body_##name);
#endif

// PSA_FUZZ_TARGET(kitti_bin) { ... uses `input` (std::string_view) ... }
#define PSA_FUZZ_TARGET(name)                              \
  static void psa_fuzz_body_##name(std::string_view input); \
  PSA_FUZZ_ENTRY(name)                                      \
  static void psa_fuzz_body_##name(std::string_view input)
