#pragma once
// Process-wide settings for training and benchmark processes on our VMs (build notes §0, §2).
namespace psa::trainer {

// glibc hands large freed blocks back to the kernel, so every new tensor of a training step faults its pages
// in again, at about 10 us per 4 KiB page on these VMs (a 10 MB activation costs 25 ms). This turns glibc's mmap
// path off (M_MMAP_MAX 0, so blocks above 32 MiB too come from the heap: a 140k x 256 float activation of the box
// head took 500 ms per elementwise op to fault in, 7-20 ms once reused) and trims only above 1 GiB free, so freed
// blocks are reused without faults.
// Process-wide and irreversible; call once at startup, before the first large allocation. Returns false if
// glibc refused a setting.
bool keep_freed_memory_for_reuse();

// Intra-op threads for torch and the sparse kernels (libtorch starts with one). 0 = every CPU this process may use.
void set_compute_threads(int threads);
int compute_threads();

}  // namespace psa::trainer
