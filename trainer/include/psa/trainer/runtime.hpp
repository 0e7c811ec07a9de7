#pragma once
// Process-wide settings for training and benchmark processes: freed-memory reuse and compute threads.
#include "psa/common/memory.hpp"

namespace psa::trainer {

// glibc's mmap path off and trimming only above 1 GiB, so activations are reused instead of faulted in again
// every step (a 140k x 256 float activation of the box head took 500 ms per elementwise op to fault in, 7-20 ms
// once reused). Call once at startup.
using psa::keep_freed_memory_for_reuse;

// Intra-op threads for torch and the sparse kernels (libtorch starts with one). 0 = every CPU this process may use.
void set_compute_threads(int threads);
int compute_threads();

}  // namespace psa::trainer
