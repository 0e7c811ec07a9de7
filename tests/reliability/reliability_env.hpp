#pragma once
// Shared pieces of the reliability tests: small deterministic SemanticKITTI-layout datasets (many small frames,
// so a random SIGKILL lands mid-batch), output-tree snapshots, and starting/killing a tool without a shell.
#include <sys/types.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::reliability {

// A few hundred ground points in rings plus `objects` box-shaped blobs; deterministic per seed.
PointCloud small_scene(unsigned seed, int objects = 3);

// <root>/sequences/SS/velodyne/NNNNNN.bin for `sequences` sequences of `frames` frames each.
void make_dataset(const std::filesystem::path& root, int sequences, int frames);

// Relative paths under `dir` whose names are atomic-write temporaries.
std::vector<std::string> temp_files(const std::filesystem::path& dir);
// psa::test::read_tree without the temporaries.
std::map<std::string, std::string> complete_files(const std::filesystem::path& dir);

// Number of complete (non-temporary) regular files under `dir`; reads names only, cheap enough to poll.
std::size_t count_complete(const std::filesystem::path& dir);

// Starts `args[0]` (a full path) with stdout/stderr sent to /dev/null; returns its pid.
pid_t spawn(const std::vector<std::string>& args);
// Polls every 2 ms until `dir` holds at least `count` complete files, `pid` exits or `max_ms` passes; returns
// true if the process is still running. Does not reap an exited process (kill_and_reap does).
bool wait_for_outputs(pid_t pid, const std::filesystem::path& dir, std::size_t count, int max_ms);
// SIGKILLs `pid` and reaps it; returns true if it was still running (the kill interrupted it).
bool kill_and_reap(pid_t pid);

// A tmpfs mounted at `dir` for the test's lifetime (needs root and mount permission); `ok()` false otherwise.
class TmpfsMount {
 public:
  TmpfsMount(const std::filesystem::path& dir, const std::string& options);
  ~TmpfsMount();
  TmpfsMount(const TmpfsMount&) = delete;
  TmpfsMount& operator=(const TmpfsMount&) = delete;
  bool ok() const { return mounted_; }
  const std::string& why_not() const { return why_not_; }

 private:
  std::filesystem::path dir_;
  bool mounted_ = false;
  std::string why_not_;
};

}  // namespace psa::reliability
