#include "psa/trainer/train/run_directory.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <system_error>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/stale_temporaries.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::train {
namespace {

constexpr const char* kStepPrefix = "step-";
constexpr const char* kCheckpointSuffix = ".ckpt";

// The step of "step-00000120.ckpt", or -1 for any other name.
std::int64_t step_of(const fs::path& file) {
  const std::string name = file.filename().string();
  const std::string prefix = kStepPrefix, suffix = kCheckpointSuffix;
  if (name.size() <= prefix.size() + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
      name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
    return -1;
  const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) return -1;
  return std::stoll(digits);
}

}  // namespace

RunDirectory::RunDirectory(fs::path root, RunDirectoryOptions options) : root_(std::move(root)), options_(options) {
  std::error_code ec;
  held_run_ = fs::exists(config_file(), ec) || fs::exists(log_file(), ec) || fs::exists(last_checkpoint(), ec) ||
              !step_checkpoints().empty();
  // Only the writer decides: another rank may start after rank 0 already wrote config.yaml of this very run.
  if (held_run_ && !options_.resume && options_.writer)
    throw UsageError("the run folder already holds a run (config.yaml, log.jsonl or checkpoints); pass --resume to "
                     "continue it or choose another --out",
                     {root_.string(), ""});
  if (!options_.writer) return;
  fs::create_directories(checkpoint_dir(), ec);
  if (ec) throw Error("cannot create the run folder: " + ec.message(), {root_.string(), ""});
  const fs::path lock = root_ / "lock";
  lock_fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0) throw Error(std::string("cannot open the lock file: ") + std::strerror(errno), {lock.string(), ""});
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
    throw UsageError("another process is training into this run folder (its lock is held)", {lock.string(), ""});
  }
  // Holding the lock, we are this folder's only writer: temporaries of a killed predecessor (a checkpoint, the log
  // truncation, the exported backbone) would otherwise pile up, at a checkpoint's size each.
  remove_stale_temporaries_in(root_);
  remove_stale_temporaries_in(checkpoint_dir());
  // The holder's pid helps whoever finds a stuck run; the lock itself is the flock, released on exit or crash.
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(lock_fd_, 0) == 0 && ::write(lock_fd_, pid.data(), pid.size()) < 0) {
    // Informational content only; the flock is what protects the folder.
  }
}

RunDirectory::~RunDirectory() {
  if (lock_fd_ >= 0) ::close(lock_fd_);  // closing releases the flock
}

fs::path RunDirectory::step_checkpoint(std::int64_t step) const {
  char name[64];
  std::snprintf(name, sizeof name, "%s%08lld%s", kStepPrefix, static_cast<long long>(step), kCheckpointSuffix);
  return checkpoint_dir() / name;
}

void RunDirectory::write_config(const std::string& yaml) const {
  if (options_.writer) write_file_atomic(config_file(), yaml);
}

std::optional<std::string> RunDirectory::stored_config() const {
  std::error_code ec;
  if (!fs::exists(config_file(), ec)) return std::nullopt;
  return read_file(config_file());
}

void RunDirectory::write_checkpoint(std::int64_t step, const std::string& bytes, int keep) const {
  if (!options_.writer) return;
  write_file_atomic(step_checkpoint(step), bytes);
  write_file_atomic(last_checkpoint(), bytes);
  if (keep <= 0) return;
  const auto steps = step_checkpoints();
  for (std::size_t i = static_cast<std::size_t>(keep); i < steps.size(); ++i) {
    std::error_code ec;
    fs::remove(steps[i], ec);  // a checkpoint that cannot be removed only costs disk space
  }
}

std::vector<fs::path> RunDirectory::step_checkpoints() const {
  std::vector<std::pair<std::int64_t, fs::path>> found;
  std::error_code ec;
  if (!fs::is_directory(checkpoint_dir(), ec)) return {};
  for (const auto& entry : fs::directory_iterator(checkpoint_dir(), ec)) {
    const std::int64_t s = step_of(entry.path());
    if (s >= 0 && entry.is_regular_file(ec)) found.emplace_back(s, entry.path());
  }
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<fs::path> out;
  for (auto& [s, p] : found) out.push_back(std::move(p));
  return out;
}

std::vector<fs::path> RunDirectory::resume_candidates() const {
  std::vector<fs::path> out;
  std::error_code ec;
  if (fs::exists(last_checkpoint(), ec)) out.push_back(last_checkpoint());
  for (auto& p : step_checkpoints()) out.push_back(std::move(p));
  return out;
}

}  // namespace psa::trainer::train
