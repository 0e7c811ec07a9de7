#include "psa/common/stale_temporaries.hpp"

#include <signal.h>
#include <sys/types.h>

#include <cerrno>
#include <cctype>
#include <string>
#include <system_error>

#include "psa/common/atomic_file.hpp"

namespace psa {

namespace {

// The pid in "<anything><pid>.<counter>", or -1 if the name does not end that way.
long writer_pid(const std::string& name) {
  const auto dot = name.rfind('.');
  if (dot == std::string::npos || dot + 1 == name.size()) return -1;
  for (std::size_t i = dot + 1; i < name.size(); ++i)
    if (!std::isdigit(static_cast<unsigned char>(name[i]))) return -1;
  std::size_t start = dot;
  while (start > 0 && std::isdigit(static_cast<unsigned char>(name[start - 1]))) --start;
  if (start == dot || dot - start > 9) return -1;
  return std::stol(name.substr(start, dot - start));
}

bool process_gone(long pid) {
  // EPERM means it exists under another user: not ours to clean.
  return pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH;
}

}  // namespace

void remove_stale_temporaries(const std::filesystem::path& target) noexcept {
  try {
    const std::filesystem::path dir = target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
    const std::string prefix = target.filename().string();
    std::error_code ec;
    std::filesystem::directory_iterator it(dir, ec), end;
    for (; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
      if (!is_atomic_temp_name(it->path())) continue;
      // Only this target's temporaries: the marker must follow the target's name directly, so that
      // "000001.clu" does not claim "000001.clu2<marker>...".
      const std::string suffix = name.substr(prefix.size());
      if (suffix[0] != '.' || !is_atomic_temp_name(std::filesystem::path(suffix))) continue;
      if (!process_gone(writer_pid(name))) continue;
      std::error_code remove_ec;
      std::filesystem::remove(it->path(), remove_ec);
    }
  } catch (...) {
    // Cleaning is best effort; writing the cache must not fail because of it.
  }
}

std::size_t remove_stale_temporaries_in(const std::filesystem::path& dir) noexcept {
  std::size_t removed = 0;
  try {
    std::error_code ec;
    std::filesystem::directory_iterator it(dir, ec), end;
    for (; !ec && it != end; it.increment(ec)) {
      if (!is_atomic_temp_name(it->path()) || !process_gone(writer_pid(it->path().filename().string()))) continue;
      std::error_code remove_ec;
      removed += std::filesystem::remove(it->path(), remove_ec);
    }
  } catch (...) {
    // Best effort, as above.
  }
  return removed;
}

}  // namespace psa
