#pragma once
// The one compile-time switch for the x86 SIMD kernels of the KD-tree kNN and the HDBSCAN MST. It says only that
// the compiler can build AVX2 and AVX-512 code (GCC or Clang on x86-64, through target attributes); whether the CPU
// runs it is checked at run time (KdTree3::avx512_available, avx2_available), so one binary serves every x86 CPU.
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define PSA_HAVE_X86_SIMD 1
#endif
