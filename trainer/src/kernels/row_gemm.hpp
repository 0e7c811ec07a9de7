#pragma once
// GEMM kernels over gathered rows for the CPU sparse convolution: the gather of the input rows and the
// scatter-add into the output rows are part of the kernel, so a kernel-map offset costs one pass and no scratch
// copies. Written for AVX-512 (runtime dispatch; `available()` says whether this CPU has it). Plain pointers,
// no torch, so this TU carries its own target flags without touching the rest of the build.
//
// Arithmetic order (what makes the results reproducible): every output element is one fused multiply-add
// chain over p = 0, 1, ... in order, started from zero, then added once into C (or stored). It does not depend
// on how the rows are split into tiles or tasks, so a convolution built from these kernels gives the same bits
// for any thread count.
#include <cstdint>

namespace psa::trainer::kernels {

// True when the CPU runs the AVX-512 kernels (AVX512F; checked once).
bool avx512_available();

// C[c_rows[r], 0:n] (+)= sum_{p < k} A[a_rows[r], p] * B[p, 0:n] for r in [0, m). A null a_rows / c_rows means
// row r itself. Within one call the c_rows must be distinct. `accumulate` false stores instead of adding.
// Leading dimensions are in elements. Requires avx512_available().
template <typename T>
void gemm_rows_avx512(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                      std::int64_t ldb, T* c, std::int64_t ldc, const std::int64_t* c_rows, bool accumulate);

// C[0:k, 0:n] += sum_{i < m} A[a_rows[i], 0:k]^T * B[b_rows[i], 0:n] (the weight gradient of one offset).
// A null a_rows / b_rows means row i itself. Requires avx512_available().
template <typename T>
void gemm_tn_rows_avx512(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                         std::int64_t ldb, const std::int64_t* b_rows, T* c, std::int64_t ldc);

// Scalar versions of both, in the same arithmetic order as the AVX-512 ones up to fused vs separate rounding:
// the reference the kernel tests compare against.
template <typename T>
void gemm_rows_reference(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                         std::int64_t ldb, T* c, std::int64_t ldc, const std::int64_t* c_rows, bool accumulate);
template <typename T>
void gemm_tn_rows_reference(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                            std::int64_t ldb, const std::int64_t* b_rows, T* c, std::int64_t ldc);

}  // namespace psa::trainer::kernels
