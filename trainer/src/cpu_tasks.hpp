#pragma once
// The task loop of the CPU kernels (sparse convolution, row-GEMM linear layers): intra-op threads take task
// indices from a shared counter, so a thread the OS has descheduled on a shared machine delays only its
// current task, not a fixed share of the work. Callers make every task's result independent of which thread
// ran it, so results do not depend on the thread count.
#include <ATen/Parallel.h>
#include <ATen/core/grad_mode.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer::cpu_tasks {

// Threads one call may use; 1 inside a parallel region (at::parallel_for then runs inline on the calling thread).
inline std::int64_t worker_slots() { return at::in_parallel_region() ? 1 : at::get_num_threads(); }

// Runs body(slot, task) for task in [0, tasks); `slot` is below worker_slots().
template <typename Body>
void run_tasks(std::int64_t tasks, const Body& body) {
  const std::int64_t threads = std::min(worker_slots(), tasks);
  if (threads <= 1) {
    for (std::int64_t t = 0; t < tasks; ++t) body(0, t);
    return;
  }
  std::atomic<std::int64_t> next{0};
  at::parallel_for(0, threads, 1, [&](std::int64_t, std::int64_t) {
    at::NoGradGuard no_grad;  // OpenMP workers do not inherit the caller's grad mode
    const std::int64_t slot = at::get_thread_num();
    if (slot >= threads) throw Error("CPU kernel: worker " + std::to_string(slot) + " outside a pool of " + std::to_string(threads));
    for (std::int64_t t = next++; t < tasks; t = next++) body(slot, t);
  });
}

// Tasks of contiguous rows: enough that two threads stay busy when one is descheduled for a while.
inline std::int64_t row_task_count(std::int64_t rows) {
  return std::clamp<std::int64_t>(rows / 256, 1, 8 * std::max<std::int64_t>(worker_slots(), 1));
}

}  // namespace psa::trainer::cpu_tasks
