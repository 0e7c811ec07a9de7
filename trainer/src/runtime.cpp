#include "psa/trainer/runtime.hpp"

#include <ATen/Parallel.h>
#include <malloc.h>

#include "psa/common/cli.hpp"

namespace psa::trainer {

bool keep_freed_memory_for_reuse() {
  constexpr int kMaxMmapThreshold = 32 << 20;  // glibc's upper limit on 64-bit
  bool ok = mallopt(M_MMAP_THRESHOLD, kMaxMmapThreshold) == 1;
  // The threshold cannot go above 32 MiB, and larger blocks (whole activations of 100k-voxel batches) would
  // still be mapped and unmapped every step; without mmap they come from the heap and stay for reuse. Arenas of
  // other threads fall back to the main heap for blocks larger than their own heaps.
  ok = mallopt(M_MMAP_MAX, 0) == 1 && ok;
  ok = mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1 && ok;
  ok = mallopt(M_TOP_PAD, 64 << 20) == 1 && ok;
  return ok;
}

void set_compute_threads(int threads) { at::set_num_threads(threads > 0 ? threads : cli::available_cpus()); }

int compute_threads() { return at::get_num_threads(); }

}  // namespace psa::trainer
