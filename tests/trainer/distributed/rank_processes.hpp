#pragma once
// Multi-rank tests on one machine: each rank is a forked child with one compute thread, joined through a
// FileStore in a TempDir. Children report through files (gtest assertions in a child would be lost) and
// leave with _exit, so the parent's gtest state and atexit handlers never run twice.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "psa/trainer/distributed/distributed_options.hpp"

namespace psa::trainer::test_dist {

// One compute thread in the parent too: forking a process whose OpenMP pool is running is not safe.
inline const bool kParentSingleThreaded = [] {
  at::set_num_threads(1);
  return true;
}();

// Options of rank `rank` of `world` meeting at `rendezvous` (a path that must not exist yet).
inline DistributedOptions file_store_options(int rank, int world, const std::filesystem::path& rendezvous) {
  DistributedOptions o;
  o.world_size = world;
  o.rank = rank;
  o.local_rank = rank;
  o.rendezvous_file = rendezvous.string();
  o.master_addr = "127.0.0.1";
  o.master_port = 29500;
  o.timeout_s = 30;
  return o;
}

// Runs body(rank) in `world` child processes; returns "" when all exit 0 within `timeout_s`, else what went
// wrong (the failing ranks' exception messages). Stragglers are killed, so a hung collective fails the test
// instead of hanging CTest.
inline std::string run_ranks(int world, const std::filesystem::path& dir, const std::function<void(int rank)>& body, double timeout_s = 60) {
  std::vector<pid_t> pids;
  for (int r = 0; r < world; ++r) {
    const pid_t pid = fork();
    if (pid < 0) return "fork failed";
    if (pid == 0) {
      int code = 0;
      try {
        at::set_num_threads(1);
        body(r);
      } catch (const std::exception& e) {
        std::ofstream(dir / ("rank" + std::to_string(r) + ".error")) << e.what();
        code = 1;
      } catch (...) {
        code = 2;
      }
      std::fflush(nullptr);
      _exit(code);
    }
    pids.push_back(pid);
  }
  std::string failures;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  std::vector<bool> done(pids.size(), false);
  std::size_t remaining = pids.size();
  while (remaining > 0) {
    for (std::size_t i = 0; i < pids.size(); ++i) {
      if (done[i]) continue;
      int status = 0;
      if (waitpid(pids[i], &status, WNOHANG) == pids[i]) {
        done[i] = true;
        --remaining;
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
          std::ifstream err(dir / ("rank" + std::to_string(i) + ".error"));
          std::string msg((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
          failures += "rank " + std::to_string(i) + " failed (status " + std::to_string(status) + "): " + msg + "\n";
        }
      }
    }
    const bool late = std::chrono::steady_clock::now() > deadline;
    if (remaining > 0 && (late || !failures.empty())) {
      // A failed rank leaves its peers blocked in a collective.
      for (std::size_t i = 0; i < pids.size(); ++i)
        if (!done[i]) {
          kill(pids[i], SIGKILL);
          waitpid(pids[i], nullptr, 0);
          done[i] = true;
          failures += "rank " + std::to_string(i) + (late ? " timed out" : " killed after a peer failed") + "\n";
        }
      remaining = 0;
    }
    if (remaining > 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return failures;
}

// Raw float64 files: the children's results for the parent to compare.
inline void write_values(const std::filesystem::path& file, const at::Tensor& t) {
  const at::Tensor d = t.detach().to(at::kDouble).contiguous().cpu();
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(d.data_ptr<double>()), static_cast<std::streamsize>(d.numel() * 8));
}
inline at::Tensor read_values(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  at::Tensor t = at::empty({static_cast<std::int64_t>(bytes.size() / 8)}, at::kDouble);
  std::memcpy(t.data_ptr<double>(), bytes.data(), bytes.size());
  return t;
}

}  // namespace psa::trainer::test_dist
