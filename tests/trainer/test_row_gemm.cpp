// The AVX-512 row kernels under the fused sparse convolution, against their scalar reference: every tile shape
// (1-6 rows, 1-4 vectors, masked tails), gathered and plain rows, store and accumulate, and that nothing outside
// the written rows and columns is touched.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "kernels/row_gemm.hpp"

namespace psa::trainer::kernels {
namespace {

template <typename T>
std::vector<T> random_values(std::size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<T> v(n);
  for (T& x : v) x = static_cast<T>(u(rng));
  return v;
}

// Distinct rows in random order: a gather / scatter index list.
std::vector<std::int64_t> distinct_rows(std::int64_t count, std::int64_t rows, std::mt19937& rng) {
  std::vector<std::int64_t> all(static_cast<std::size_t>(rows));
  for (std::int64_t i = 0; i < rows; ++i) all[static_cast<std::size_t>(i)] = i;
  std::shuffle(all.begin(), all.end(), rng);
  all.resize(static_cast<std::size_t>(count));
  return all;
}

template <typename T>
double tolerance(std::int64_t k) {
  return (std::is_same_v<T, float> ? 2e-6 : 1e-14) * static_cast<double>(k + 1);
}

template <typename T>
void check_rows_kernel(std::int64_t m, std::int64_t n, std::int64_t k, bool gathered, bool accumulate, std::mt19937& rng) {
  const std::int64_t a_rows_total = m + 7, c_rows_total = m + 5, lda = k + 3, ldb = n + 2, ldc = n + 9;
  const auto a = random_values<T>(static_cast<std::size_t>(a_rows_total * lda), rng);
  const auto b = random_values<T>(static_cast<std::size_t>(k * ldb), rng);
  const auto c0 = random_values<T>(static_cast<std::size_t>(c_rows_total * ldc), rng);
  const auto a_rows = distinct_rows(m, a_rows_total, rng), c_rows = distinct_rows(m, c_rows_total, rng);
  std::vector<T> expected = c0, got = c0;
  gemm_rows_reference<T>(m, n, k, a.data(), lda, gathered ? a_rows.data() : nullptr, b.data(), ldb, expected.data(), ldc,
                         gathered ? c_rows.data() : nullptr, accumulate);
  gemm_rows_avx512<T>(m, n, k, a.data(), lda, gathered ? a_rows.data() : nullptr, b.data(), ldb, got.data(), ldc, gathered ? c_rows.data() : nullptr,
                      accumulate);
  double worst = 0;
  std::int64_t changed_outside = 0;
  for (std::int64_t r = 0; r < c_rows_total; ++r)
    for (std::int64_t j = 0; j < ldc; ++j) {
      const auto i = static_cast<std::size_t>(r * ldc + j);
      if (j >= n && got[i] != c0[i]) ++changed_outside;
      worst = std::max(worst, std::abs(static_cast<double>(got[i]) - static_cast<double>(expected[i])));
    }
  EXPECT_LE(worst, tolerance<T>(k)) << "m " << m << " n " << n << " k " << k << " gathered " << gathered << " accumulate " << accumulate;
  EXPECT_EQ(changed_outside, 0) << "columns past n written; m " << m << " n " << n;
}

template <typename T>
void check_tn_kernel(std::int64_t m, std::int64_t n, std::int64_t k, bool gathered, std::mt19937& rng) {
  const std::int64_t rows_total = m + 4, lda = k + 1, ldb = n + 3, ldc = n + 5;
  const auto a = random_values<T>(static_cast<std::size_t>(rows_total * lda), rng);
  const auto b = random_values<T>(static_cast<std::size_t>(rows_total * ldb), rng);
  const auto c0 = random_values<T>(static_cast<std::size_t>((k + 2) * ldc), rng);
  const auto a_rows = distinct_rows(m, rows_total, rng), b_rows = distinct_rows(m, rows_total, rng);
  std::vector<T> expected = c0, got = c0;
  gemm_tn_rows_reference<T>(m, n, k, a.data(), lda, gathered ? a_rows.data() : nullptr, b.data(), ldb, gathered ? b_rows.data() : nullptr,
                            expected.data(), ldc);
  gemm_tn_rows_avx512<T>(m, n, k, a.data(), lda, gathered ? a_rows.data() : nullptr, b.data(), ldb, gathered ? b_rows.data() : nullptr, got.data(),
                         ldc);
  double worst = 0;
  std::int64_t changed_outside = 0;
  for (std::int64_t p = 0; p < k + 2; ++p)
    for (std::int64_t j = 0; j < ldc; ++j) {
      const auto i = static_cast<std::size_t>(p * ldc + j);
      if ((p >= k || j >= n) && got[i] != c0[i]) ++changed_outside;
      worst = std::max(worst, std::abs(static_cast<double>(got[i]) - static_cast<double>(expected[i])));
    }
  EXPECT_LE(worst, tolerance<T>(m)) << "m " << m << " n " << n << " k " << k << " gathered " << gathered;
  EXPECT_EQ(changed_outside, 0) << "entries outside [k, n) written; m " << m << " n " << n << " k " << k;
}

template <typename T>
void check_every_shape() {
  std::mt19937 rng(11);
  for (std::int64_t m : {0, 1, 5, 6, 7, 13, 40})
    for (std::int64_t n : {1, 7, 8, 9, 16, 17, 31, 32, 33, 64, 65, 96, 130})
      for (std::int64_t k : {1, 4, 6, 7, 19}) {
        check_rows_kernel<T>(m, n, k, true, true, rng);
        check_rows_kernel<T>(m, n, k, false, false, rng);
        check_tn_kernel<T>(m, n, k, true, rng);
        check_tn_kernel<T>(m, n, k, false, rng);
      }
}

TEST(RowGemm, FloatMatchesReferenceForEveryTileShape) {
  if (!avx512_available()) GTEST_SKIP() << "this CPU has no AVX-512F; the fused kernels are not used here";
  check_every_shape<float>();
}

TEST(RowGemm, DoubleMatchesReferenceForEveryTileShape) {
  if (!avx512_available()) GTEST_SKIP() << "this CPU has no AVX-512F; the fused kernels are not used here";
  check_every_shape<double>();
}

TEST(RowGemm, ResultDoesNotDependOnTheRowSplit) {
  // The fused convolution splits rows into tasks at arbitrary boundaries; each row must come out bit-identical.
  if (!avx512_available()) GTEST_SKIP() << "this CPU has no AVX-512F";
  std::mt19937 rng(3);
  const std::int64_t m = 50, n = 70, k = 33;
  const auto a = random_values<float>(static_cast<std::size_t>(m * k), rng), b = random_values<float>(static_cast<std::size_t>(k * n), rng);
  std::vector<float> whole(static_cast<std::size_t>(m * n)), split(static_cast<std::size_t>(m * n));
  gemm_rows_avx512<float>(m, n, k, a.data(), k, nullptr, b.data(), n, whole.data(), n, nullptr, false);
  for (std::int64_t r0 = 0; r0 < m;) {
    const std::int64_t rows = std::min<std::int64_t>(m - r0, 1 + r0 % 7);
    gemm_rows_avx512<float>(rows, n, k, a.data() + r0 * k, k, nullptr, b.data(), n, split.data() + r0 * n, n, nullptr, false);
    r0 += rows;
  }
  EXPECT_EQ(whole, split);
}

}  // namespace
}  // namespace psa::trainer::kernels
