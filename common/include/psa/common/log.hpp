#pragma once
// Minimal thread-safe logging to stderr. Tools keep stdout for data (JSON, text dumps) so they pipe cleanly.
#include <string>
#include <string_view>

namespace psa::log {

enum class Level { trace = 0, debug, info, warn, error, off };

void set_level(Level level);
Level level();
// Parses "trace|debug|info|warn|error|off"; throws psa::UsageError listing the valid names.
Level parse_level(std::string_view name);
bool enabled(Level level);
void write(Level level, std::string_view message);

inline void trace(std::string_view m) { write(Level::trace, m); }
inline void debug(std::string_view m) { write(Level::debug, m); }
inline void info(std::string_view m) { write(Level::info, m); }
inline void warn(std::string_view m) { write(Level::warn, m); }
inline void error(std::string_view m) { write(Level::error, m); }

}  // namespace psa::log
