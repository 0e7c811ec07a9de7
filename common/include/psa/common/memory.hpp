#pragma once
// Process-wide allocator setting for the long-running tools: a first-touch page fault was measured at about
// 10-13 us per 4 KiB page on a virtual machine, so re-faulting large working arrays every frame is expensive.
namespace psa {

// glibc hands large freed blocks back to the kernel (mmap above the dynamic threshold, trimming of the heap
// top), so a loop that allocates the same 10 MB working arrays for every frame or training step faults all of
// their pages in again each time: 13 MB of HDBSCAN neighbour lists cost ~40 ms of faults per frame, about as
// much as computing them. This turns glibc's mmap path off (M_MMAP_MAX 0, so blocks above the 32 MiB threshold
// limit too come from the heap) and trims only above 1 GiB free, so freed blocks are reused without faults.
// Process-wide and irreversible; call once at startup, before the first large allocation. Returns false if
// glibc refused a setting (or on a C library without mallopt, where it does nothing).
bool keep_freed_memory_for_reuse();

}  // namespace psa
