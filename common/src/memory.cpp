#include "psa/common/memory.hpp"

#include <cstddef>  // defines __GLIBC__ (via <features.h>) on glibc systems, before the test below

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace psa {

bool keep_freed_memory_for_reuse() {
#if defined(__GLIBC__)
  constexpr int kMaxMmapThreshold = 32 << 20;  // glibc's upper limit on 64-bit
  bool ok = mallopt(M_MMAP_THRESHOLD, kMaxMmapThreshold) == 1;
  // Blocks above the threshold (whole activations of 100k-voxel training batches) would still be mapped and
  // unmapped every time; without mmap they come from the heap and stay for reuse. Arenas of other threads fall
  // back to the main heap for blocks larger than their own heaps.
  ok = mallopt(M_MMAP_MAX, 0) == 1 && ok;
  ok = mallopt(M_TRIM_THRESHOLD, -1) == 1 && ok;  // never trim: a training step frees more than 1 GiB and faulted it in again
  ok = mallopt(M_TOP_PAD, 64 << 20) == 1 && ok;
  return ok;
#else
  return false;
#endif
}

}  // namespace psa
