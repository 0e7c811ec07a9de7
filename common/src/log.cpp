#include "psa/common/log.hpp"

#include <atomic>
#include <cstdio>
#include <mutex>

#include "psa/common/error.hpp"
#include "psa/common/progress.hpp"

namespace psa::log {
namespace {
std::atomic<Level> g_level{Level::info};
std::mutex g_mutex;
constexpr const char* kNames[] = {"trace", "debug", "info", "warn", "error", "off"};
}  // namespace

void set_level(Level l) { g_level = l; }
Level level() { return g_level; }

Level parse_level(std::string_view name) {
  for (int i = 0; i <= static_cast<int>(Level::off); ++i)
    if (name == kNames[i]) return static_cast<Level>(i);
  throw UsageError("unknown log level '" + std::string(name) + "' (valid: trace, debug, info, warn, error, off)");
}

bool enabled(Level l) { return l >= g_level.load() && l != Level::off; }

void write(Level l, std::string_view message) {
  if (!enabled(l)) return;
  std::lock_guard lock(g_mutex);
  // A live progress bar owns the current terminal line; clear it so the message is not glued to it.
  detail::clear_progress_line();
  std::fprintf(stderr, "[%s] %.*s\n", kNames[static_cast<int>(l)], static_cast<int>(message.size()), message.data());
  std::fflush(stderr);
}

}  // namespace psa::log
