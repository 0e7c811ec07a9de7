#include "psa/common/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace psa {
namespace {
std::atomic<bool> g_bar_active{false};

std::string format_duration(double s) {
  if (!(s >= 0) || s > 1e7) return "?";
  const long t = static_cast<long>(s + 0.5);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", t / 60, t % 60);
  return buf;
}
}  // namespace

namespace detail {
void clear_progress_line() {
  if (g_bar_active) std::fputs("\r\033[K", stderr);
}
}  // namespace detail

ProgressMode progress_mode_for(bool quiet) { return quiet ? ProgressMode::silent : ProgressMode::automatic; }

Progress::Progress(std::string label, std::size_t total, ProgressMode mode, double line_interval_s)
    : label_(std::move(label)), total_(total), mode_(mode), line_interval_s_(line_interval_s) {
  if (mode_ == ProgressMode::automatic) mode_ = isatty(STDERR_FILENO) ? ProgressMode::bar : ProgressMode::lines;
  start_ = last_print_ = std::chrono::steady_clock::now();
  if (mode_ == ProgressMode::bar) g_bar_active = true;
}

Progress::~Progress() { finish(); }

void Progress::advance(std::size_t n) {
  done_ += n;
  maybe_print(false);
}

void Progress::set_status(std::string status) {
  std::lock_guard lock(mutex_);
  status_ = std::move(status);
}

std::string Progress::render() const {
  const std::size_t done = done_;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? done / elapsed : 0.0;
  char buf[160];
  // Built with append(): GCC 12 gives a false -Wrestrict on chains of operator+ with literals.
  std::string out = label_;
  out.append(" ").append(std::to_string(done)).append("/").append(std::to_string(total_));
  if (total_ > 0) {
    std::snprintf(buf, sizeof buf, " %5.1f%%", 100.0 * done / total_);
    out += buf;
  }
  std::snprintf(buf, sizeof buf, " %.2f/s", rate);
  out += buf;
  if (done < total_ && rate > 0) out.append(" ETA ").append(format_duration((total_ - done) / rate));
  out.append(" elapsed ").append(format_duration(elapsed));
  std::lock_guard lock(mutex_);
  if (!status_.empty()) out.append(" ").append(status_);
  return out;
}

void Progress::maybe_print(bool force) {
  if (mode_ == ProgressMode::silent) return;
  const auto now = std::chrono::steady_clock::now();
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    const double since = std::chrono::duration<double>(now - last_print_).count();
    const double interval = mode_ == ProgressMode::bar ? 0.1 : line_interval_s_;
    if (!force && since < interval) return;
    last_print_ = now;
  }
  const std::string line = render();
  if (mode_ == ProgressMode::bar) {
    const std::size_t width = 24;
    const std::size_t filled = total_ ? width * std::min(done_.load(), total_) / total_ : 0;
    std::string bar(1, '[');
    bar.append(filled, '#').append(width - filled, '.').append("] ");
    std::fprintf(stderr, "\r\033[K%s%s", bar.c_str(), line.c_str());
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  std::fflush(stderr);
}

void Progress::finish() {
  if (mode_ == ProgressMode::silent) return;
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
  }
  maybe_print(true);
  std::lock_guard lock(mutex_);
  finished_ = true;
  if (mode_ == ProgressMode::bar) {
    std::fputc('\n', stderr);
    g_bar_active = false;
  }
}

}  // namespace psa
