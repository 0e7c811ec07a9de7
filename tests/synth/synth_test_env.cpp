// Makes the suite find ../shared and the built tools even when CTest passes no environment (the paths are
// compiled in by tests/synth/CMakeLists.txt); values already in the environment win.
#include <cstdlib>

namespace {
const bool environment_ready = [] {
  ::setenv("PSA_SHARED_DIR", PSA_SYNTH_TEST_SHARED_DIR, 0);
  ::setenv("PSA_BIN_DIR", PSA_SYNTH_TEST_BIN_DIR, 0);
  return true;
}();
}  // namespace
