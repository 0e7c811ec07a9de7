// AVX-512 GEMM tiles over gathered rows. A tile holds up to 6 rows x 4 vectors of C in 24 of the 32 vector
// registers; per step p it loads 4 vectors of B and broadcasts one element of each of its rows of A. B is a
// weight slice (at most a few hundred KiB), so it stays in L2 while the rows stream through.
#include "row_gemm.hpp"

#include <immintrin.h>

#include <algorithm>
#include <cstring>

namespace psa::trainer::kernels {

namespace {

constexpr int kMaxRows = 6;     // rows of C per tile
constexpr int kMaxVectors = 4;  // vectors of C per tile row

// The two lane types behind one interface, so each tile is written once.
struct FloatLanes {
  using Scalar = float;
  using Reg = __m512;
  using Mask = __mmask16;
  static constexpr int kWidth = 16;
};
struct DoubleLanes {
  using Scalar = double;
  using Reg = __m512d;
  using Mask = __mmask8;
  static constexpr int kWidth = 8;
};

template <typename T>
struct LanesOf;
template <>
struct LanesOf<float> {
  using type = FloatLanes;
};
template <>
struct LanesOf<double> {
  using type = DoubleLanes;
};

#pragma GCC push_options
#pragma GCC target("avx512f")

// Everything a tile calls is inlined into it, so its accumulator array lives in registers (a call taking the
// array by reference made GCC spill all 24 accumulators to the stack on every step).
#define PSA_INLINE [[gnu::always_inline]] inline

PSA_INLINE __m512 zero(FloatLanes) { return _mm512_setzero_ps(); }
PSA_INLINE __m512d zero(DoubleLanes) { return _mm512_setzero_pd(); }
PSA_INLINE __m512 broadcast(FloatLanes, const float* p) { return _mm512_set1_ps(*p); }
PSA_INLINE __m512d broadcast(DoubleLanes, const double* p) { return _mm512_set1_pd(*p); }
PSA_INLINE __m512 load(FloatLanes, __mmask16 m, const float* p) { return _mm512_maskz_loadu_ps(m, p); }
PSA_INLINE __m512d load(DoubleLanes, __mmask8 m, const double* p) { return _mm512_maskz_loadu_pd(m, p); }
PSA_INLINE void store(FloatLanes, __mmask16 m, float* p, __m512 v) { _mm512_mask_storeu_ps(p, m, v); }
PSA_INLINE void store(DoubleLanes, __mmask8 m, double* p, __m512d v) { _mm512_mask_storeu_pd(p, m, v); }
PSA_INLINE __m512 fma(__m512 a, __m512 b, __m512 c) { return _mm512_fmadd_ps(a, b, c); }
PSA_INLINE __m512d fma(__m512d a, __m512d b, __m512d c) { return _mm512_fmadd_pd(a, b, c); }
PSA_INLINE __m512 add(__m512 a, __m512 b) { return _mm512_add_ps(a, b); }
PSA_INLINE __m512d add(__m512d a, __m512d b) { return _mm512_add_pd(a, b); }

// Mask of vector v of a tile whose last vector holds `tail` valid lanes (1..width).
template <typename L>
PSA_INLINE typename L::Mask lane_mask(int v, int vectors, int tail) {
  const int valid = v + 1 < vectors ? L::kWidth : tail;
  return static_cast<typename L::Mask>((std::uint32_t{1} << valid) - 1u);
}

// Stores or adds a finished tile into its C rows.
template <typename L, int MR, int NV>
PSA_INLINE void write_tile(typename L::Reg (&acc)[MR][NV], typename L::Scalar* const* c_row, int tail, bool accumulate) {
  #pragma GCC unroll 8
  for (int r = 0; r < MR; ++r)
    #pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) {
      const auto mask = lane_mask<L>(v, NV, tail);
      typename L::Scalar* p = c_row[r] + v * L::kWidth;
      store(L{}, mask, p, accumulate ? add(load(L{}, mask, p), acc[r][v]) : acc[r][v]);
    }
}

// The two ways a tile walks its steps. At step s each of its MR rows broadcasts one scalar of A and all rows
// share NV vectors of one row of B.
//   RowSteps (C = A B, A rows gathered): step p reads A[row r][p] and B[p].
//   PairSteps (C += A^T B over gathered pairs, the weight gradient): step i reads A[pair i][c0 + r] and B[pair i].
template <typename S>
struct RowSteps {
  const S* const* a_row;  // the tile's MR rows of A
  const S* b;             // B at the tile's first column
  std::int64_t ldb;
  PSA_INLINE const S* a_base(std::int64_t) const { return nullptr; }
  PSA_INLINE const S* a_value(const S*, std::int64_t p, int r) const { return a_row[r] + p; }
  PSA_INLINE const S* b_row(std::int64_t p) const { return b + p * ldb; }
};
template <typename S>
struct PairSteps {
  const S* a;  // A at the tile's first k index
  std::int64_t lda;
  const std::int64_t* a_rows;  // null: pair i reads row i
  const S* b;                  // B at the tile's first column
  std::int64_t ldb;
  const std::int64_t* b_rows;
  PSA_INLINE const S* a_base(std::int64_t i) const { return a + (a_rows ? a_rows[i] : i) * lda; }
  PSA_INLINE const S* a_value(const S* base, std::int64_t, int r) const { return base + r; }
  PSA_INLINE const S* b_row(std::int64_t i) const { return b + (b_rows ? b_rows[i] : i) * ldb; }
};

// MR rows x NV vectors of C (c_row, the last vector `tail` lanes wide) from `steps` steps of `walk`.
template <typename L, int MR, int NV, typename Walk>
void tile(const Walk& walk, std::int64_t steps, typename L::Scalar* const* c_row, int tail, bool accumulate) {
  typename L::Reg acc[MR][NV];
  #pragma GCC unroll 8
  for (int r = 0; r < MR; ++r)
    #pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) acc[r][v] = zero(L{});
  typename L::Mask masks[NV];
  #pragma GCC unroll 8
  for (int v = 0; v < NV; ++v) masks[v] = lane_mask<L>(v, NV, tail);
  for (std::int64_t s = 0; s < steps; ++s) {
    const typename L::Scalar* base = walk.a_base(s);
    const typename L::Scalar* b = walk.b_row(s);
    typename L::Reg bv[NV];
    #pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) bv[v] = load(L{}, masks[v], b + v * L::kWidth);
    #pragma GCC unroll 8
    for (int r = 0; r < MR; ++r) {
      const typename L::Reg av = broadcast(L{}, walk.a_value(base, s, r));
      #pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) acc[r][v] = fma(av, bv[v], acc[r][v]);
    }
  }
  write_tile<L, MR, NV>(acc, c_row, tail, accumulate);
}

// Compile-time (rows, vectors) for a runtime tile shape.
template <typename L, int MR, typename Walk>
void tile_by_vectors(int vectors, const Walk& walk, std::int64_t steps, typename L::Scalar* const* c_row, int tail, bool accumulate) {
  switch (vectors) {
    case 1: return tile<L, MR, 1>(walk, steps, c_row, tail, accumulate);
    case 2: return tile<L, MR, 2>(walk, steps, c_row, tail, accumulate);
    case 3: return tile<L, MR, 3>(walk, steps, c_row, tail, accumulate);
    default: return tile<L, MR, 4>(walk, steps, c_row, tail, accumulate);
  }
}

template <typename L, typename Walk>
void tile_of_shape(int rows, int vectors, const Walk& walk, std::int64_t steps, typename L::Scalar* const* c_row, int tail, bool accumulate) {
  switch (rows) {
    case 1: return tile_by_vectors<L, 1>(vectors, walk, steps, c_row, tail, accumulate);
    case 2: return tile_by_vectors<L, 2>(vectors, walk, steps, c_row, tail, accumulate);
    case 3: return tile_by_vectors<L, 3>(vectors, walk, steps, c_row, tail, accumulate);
    case 4: return tile_by_vectors<L, 4>(vectors, walk, steps, c_row, tail, accumulate);
    case 5: return tile_by_vectors<L, 5>(vectors, walk, steps, c_row, tail, accumulate);
    default: return tile_by_vectors<L, 6>(vectors, walk, steps, c_row, tail, accumulate);
  }
}

// Column blocks of up to kMaxVectors vectors: block j covers columns [j * block, min(n, (j + 1) * block)).
struct ColumnBlock {
  std::int64_t first;
  int vectors;
  int tail;  // valid lanes of the last vector
};

template <typename L>
ColumnBlock column_block(std::int64_t col0, std::int64_t n) {
  const std::int64_t cols = std::min<std::int64_t>(n - col0, kMaxVectors * L::kWidth);
  const int vectors = static_cast<int>((cols + L::kWidth - 1) / L::kWidth);
  return {col0, vectors, static_cast<int>(cols - (vectors - 1) * L::kWidth)};
}

template <typename L>
void gemm_rows_impl(std::int64_t m, std::int64_t n, std::int64_t k, const typename L::Scalar* a, std::int64_t lda, const std::int64_t* a_rows,
                    const typename L::Scalar* b, std::int64_t ldb, typename L::Scalar* c, std::int64_t ldc, const std::int64_t* c_rows, bool accumulate) {
  using S = typename L::Scalar;
  for (std::int64_t r0 = 0; r0 < m; r0 += kMaxRows) {
    const int rows = static_cast<int>(std::min<std::int64_t>(kMaxRows, m - r0));
    // Slots past `rows` repeat the first row; the tile never reads them.
    const S* a_row[kMaxRows];
    S* c_base[kMaxRows];
    for (int r = 0; r < kMaxRows; ++r) {
      const std::int64_t i = r0 + (r < rows ? r : 0);
      a_row[r] = a + (a_rows ? a_rows[i] : i) * lda;
      c_base[r] = c + (c_rows ? c_rows[i] : i) * ldc;
    }
    for (std::int64_t col0 = 0; col0 < n; col0 += kMaxVectors * L::kWidth) {
      const ColumnBlock block = column_block<L>(col0, n);
      S* c_row[kMaxRows];
      for (int r = 0; r < kMaxRows; ++r) c_row[r] = c_base[r] + col0;
      tile_of_shape<L>(rows, block.vectors, RowSteps<S>{a_row, b + col0, ldb}, k, c_row, block.tail, accumulate);
    }
  }
}

template <typename L>
void gemm_tn_impl(std::int64_t m, std::int64_t n, std::int64_t k, const typename L::Scalar* a, std::int64_t lda, const std::int64_t* a_rows,
                  const typename L::Scalar* b, std::int64_t ldb, const std::int64_t* b_rows, typename L::Scalar* c, std::int64_t ldc) {
  using S = typename L::Scalar;
  for (std::int64_t p0 = 0; p0 < k; p0 += kMaxRows) {
    const int rows = static_cast<int>(std::min<std::int64_t>(kMaxRows, k - p0));
    for (std::int64_t col0 = 0; col0 < n; col0 += kMaxVectors * L::kWidth) {
      const ColumnBlock block = column_block<L>(col0, n);
      S* c_row[kMaxRows];
      for (int r = 0; r < kMaxRows; ++r) c_row[r] = c + (p0 + (r < rows ? r : 0)) * ldc + col0;  // unused slots repeat row p0
      tile_of_shape<L>(rows, block.vectors, PairSteps<S>{a + p0, lda, a_rows, b + col0, ldb, b_rows}, m, c_row, block.tail, true);
    }
  }
}

#undef PSA_INLINE
#pragma GCC pop_options

}  // namespace

bool avx512_available() {
  static const bool available = __builtin_cpu_supports("avx512f");
  return available;
}

template <typename T>
void gemm_rows_avx512(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                      std::int64_t ldb, T* c, std::int64_t ldc, const std::int64_t* c_rows, bool accumulate) {
  gemm_rows_impl<typename LanesOf<T>::type>(m, n, k, a, lda, a_rows, b, ldb, c, ldc, c_rows, accumulate);
}

template <typename T>
void gemm_tn_rows_avx512(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                         std::int64_t ldb, const std::int64_t* b_rows, T* c, std::int64_t ldc) {
  gemm_tn_impl<typename LanesOf<T>::type>(m, n, k, a, lda, a_rows, b, ldb, b_rows, c, ldc);
}

template <typename T>
void gemm_rows_reference(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                         std::int64_t ldb, T* c, std::int64_t ldc, const std::int64_t* c_rows, bool accumulate) {
  for (std::int64_t r = 0; r < m; ++r) {
    const T* ar = a + (a_rows ? a_rows[r] : r) * lda;
    T* cr = c + (c_rows ? c_rows[r] : r) * ldc;
    for (std::int64_t j = 0; j < n; ++j) {
      T sum = 0;
      for (std::int64_t p = 0; p < k; ++p) sum += ar[p] * b[p * ldb + j];
      cr[j] = accumulate ? cr[j] + sum : sum;
    }
  }
}

template <typename T>
void gemm_tn_rows_reference(std::int64_t m, std::int64_t n, std::int64_t k, const T* a, std::int64_t lda, const std::int64_t* a_rows, const T* b,
                            std::int64_t ldb, const std::int64_t* b_rows, T* c, std::int64_t ldc) {
  for (std::int64_t p = 0; p < k; ++p)
    for (std::int64_t j = 0; j < n; ++j) {
      T sum = 0;
      for (std::int64_t i = 0; i < m; ++i) sum += a[(a_rows ? a_rows[i] : i) * lda + p] * b[(b_rows ? b_rows[i] : i) * ldb + j];
      c[p * ldc + j] += sum;
    }
}

#define PSA_ROW_GEMM_INSTANTIATE(T)                                                                                                                 \
  template void gemm_rows_avx512<T>(std::int64_t, std::int64_t, std::int64_t, const T*, std::int64_t, const std::int64_t*, const T*, std::int64_t, \
                                    T*, std::int64_t, const std::int64_t*, bool);                                                                   \
  template void gemm_tn_rows_avx512<T>(std::int64_t, std::int64_t, std::int64_t, const T*, std::int64_t, const std::int64_t*, const T*,            \
                                       std::int64_t, const std::int64_t*, T*, std::int64_t);                                                        \
  template void gemm_rows_reference<T>(std::int64_t, std::int64_t, std::int64_t, const T*, std::int64_t, const std::int64_t*, const T*,            \
                                       std::int64_t, T*, std::int64_t, const std::int64_t*, bool);                                                  \
  template void gemm_tn_rows_reference<T>(std::int64_t, std::int64_t, std::int64_t, const T*, std::int64_t, const std::int64_t*, const T*,         \
                                          std::int64_t, const std::int64_t*, T*, std::int64_t);
PSA_ROW_GEMM_INSTANTIATE(float)
PSA_ROW_GEMM_INSTANTIATE(double)
#undef PSA_ROW_GEMM_INSTANTIATE

}  // namespace psa::trainer::kernels
