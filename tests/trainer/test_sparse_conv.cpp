// Exactness of the sparse convolutions: forward output and the gradients w.r.t. features and weight equal
// torch's dense conv3d / conv_transpose3d on a zero-filled grid, restricted to the active sites (fp64, 1e-9),
// for both compute paths and both kernel-map builders.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <string>
#include <vector>

#include "psa/common/error.hpp"
#include "psa/trainer/sparse_conv.hpp"
#include "trainer_test_util.hpp"

namespace psa::trainer {
namespace {

using test_util::DenseGrid;
using test_util::grid_for;
using test_util::max_abs_diff;
using test_util::random_coordinates;

constexpr double kTolerance = 1e-9;
const std::array<int, 3> kFarOrigin = {-1000003, 5000001, -7};  // negative and far from the origin

struct Case {
  int kernel = 3, stride = 1, dilation = 1;
  bool transposed = false;
  int batch = 1, extent = 7;
  double density = 0.3;
  std::string name() const {
    return (transposed ? "transposed k" : "conv k") + std::to_string(kernel) + " s" + std::to_string(stride) + " d" + std::to_string(dilation) +
           " batch " + std::to_string(batch);
  }
};

struct Engine {
  ComputeBackend backend;
  KernelMapMethod method;
  std::int64_t chunk_rows = 0;
  CpuGemm gemm = CpuGemm::blas;
  EngineOptions options() const { return EngineOptions{method, backend, chunk_rows, gemm}; }
};

bool fused_available() { return resolve_cpu_gemm(CpuGemm::automatic) == CpuGemm::fused; }

// Every compute path; the fused AVX-512 kernels only where the CPU has them (said once on stderr otherwise).
std::vector<Engine> engines() {
  std::vector<Engine> e = {{ComputeBackend::cpu_kernels, KernelMapMethod::cpu_hash, 0, CpuGemm::blas},
                           {ComputeBackend::tensor_ops, KernelMapMethod::sorted_search},
                           {ComputeBackend::cpu_kernels, KernelMapMethod::sorted_search, 3, CpuGemm::blas}};
  if (fused_available()) {
    e.push_back({ComputeBackend::cpu_kernels, KernelMapMethod::cpu_hash, 0, CpuGemm::fused});
    e.push_back({ComputeBackend::cpu_kernels, KernelMapMethod::sorted_search, 3, CpuGemm::fused});
  } else {
    static bool said = false;
    if (!said) std::fprintf(stderr, "note: this CPU has no AVX-512F; the fused CPU kernels are not tested here\n");
    said = true;
  }
  return e;
}
const std::vector<Engine> kEngines = engines();

struct Comparison {
  double output = 0, grad_features = 0, grad_weight = 0;
  std::int64_t output_rows = 0;
};

const auto kDouble = at::TensorOptions().dtype(at::kDouble);

// Submanifold / strided convolution against conv3d.
Comparison compare_conv(const Case& c, const Engine& engine, std::uint64_t seed, int cin = 3, int cout = 4) {
  at::manual_seed(seed);
  const at::Tensor coords = random_coordinates(c.batch, c.extent, c.density, kFarOrigin, seed);
  const at::Tensor feats = at::randn({coords.size(0), cin}, kDouble).requires_grad_();
  const at::Tensor dense_w = at::randn({cout, cin, c.kernel, c.kernel, c.kernel}, kDouble).requires_grad_();
  const at::Tensor w = sparse_weight_from_conv3d(dense_w.detach()).requires_grad_();

  const SparseTensor x(coords, feats, engine.options());
  const SparseTensor y = sparse_conv(x, w, SparseConvParams{c.kernel, c.stride, c.dilation, false});
  const at::Tensor r = at::randn({y.rows(), cout}, kDouble);
  (y.features() * r).sum().backward();

  const bool submanifold = c.stride == 1;
  const std::int64_t reach = c.dilation * (c.kernel - 1);
  const DenseGrid in_grid = grid_for(coords, c.stride, submanifold ? 0 : reach + c.stride, c.batch);
  const at::Tensor dense_x = in_grid.scatter(coords, feats).requires_grad_();
  const at::Tensor dense_y = at::conv3d(dense_x, dense_w, {}, c.stride, submanifold ? reach / 2 : 0, c.dilation);
  DenseGrid out_grid = in_grid;
  for (int a = 0; a < 3; ++a) {
    out_grid.origin[static_cast<std::size_t>(a)] = in_grid.origin[static_cast<std::size_t>(a)] / c.stride;
    out_grid.size[static_cast<std::size_t>(a)] = dense_y.size(a + 2);
  }
  const at::Tensor expected = out_grid.gather(dense_y, y.coordinates());
  (expected * r).sum().backward();

  Comparison cmp;
  cmp.output_rows = y.rows();
  cmp.output = max_abs_diff(y.features(), expected);
  cmp.grad_features = max_abs_diff(feats.grad(), in_grid.gather(dense_x.grad(), coords));
  cmp.grad_weight = max_abs_diff(w.grad(), sparse_weight_from_conv3d(dense_w.grad()));
  return cmp;
}

// Transposed convolution (coarse -> fine) against conv_transpose3d.
Comparison compare_transposed(const Case& c, const Engine& engine, std::uint64_t seed) {
  const int cin = 3, cout = 2;
  at::manual_seed(seed);
  const at::Tensor fine = random_coordinates(c.batch, c.extent, c.density, kFarOrigin, seed);
  const SparseTensor fine_tensor(fine, at::zeros({fine.size(0), 1}, kDouble), engine.options());
  const auto manager = fine_tensor.manager();
  const at::Tensor coarse = manager->coordinates(c.stride);
  const at::Tensor feats = at::randn({coarse.size(0), cin}, kDouble).requires_grad_();
  const at::Tensor dense_w = at::randn({cin, cout, c.kernel, c.kernel, c.kernel}, kDouble).requires_grad_();
  const at::Tensor w = sparse_weight_from_conv_transpose3d(dense_w.detach()).requires_grad_();

  const SparseTensor x(manager, c.stride, feats);
  const SparseTensor y = sparse_conv(x, w, SparseConvParams{c.kernel, c.stride, c.dilation, true});
  EXPECT_EQ(y.stride(), 1);
  const at::Tensor r = at::randn({y.rows(), cout}, kDouble);
  (y.features() * r).sum().backward();

  const std::int64_t reach = c.dilation * (c.kernel - 1);
  at::Tensor dense_y, dense_x;
  DenseGrid coarse_grid, fine_grid;
  if (c.stride == 1) {
    coarse_grid = grid_for(coarse, 1, 0, c.batch);
    dense_x = coarse_grid.scatter(coarse, feats).requires_grad_();
    dense_y = at::conv_transpose3d(dense_x, dense_w, {}, 1, reach / 2, 0, 1, c.dilation);
    fine_grid = coarse_grid;
  } else {
    fine_grid = grid_for(fine, c.stride, 0, c.batch);
    coarse_grid = fine_grid;
    const at::Tensor top = std::get<0>(coarse.to(at::kLong).max(0));
    for (int a = 0; a < 3; ++a) {
      coarse_grid.origin[static_cast<std::size_t>(a)] = fine_grid.origin[static_cast<std::size_t>(a)] / c.stride;
      coarse_grid.size[static_cast<std::size_t>(a)] = top[a + 1].item<std::int64_t>() - coarse_grid.origin[static_cast<std::size_t>(a)] + 2;
    }
    dense_x = coarse_grid.scatter(coarse, feats).requires_grad_();
    dense_y = at::conv_transpose3d(dense_x, dense_w, {}, c.stride, 0, 0, 1, c.dilation);
    for (int a = 0; a < 3; ++a) fine_grid.size[static_cast<std::size_t>(a)] = dense_y.size(a + 2);
  }
  const at::Tensor expected = fine_grid.gather(dense_y, fine);
  (expected * r).sum().backward();

  Comparison cmp;
  cmp.output_rows = y.rows();
  cmp.output = max_abs_diff(y.features(), expected);
  cmp.grad_features = max_abs_diff(feats.grad(), coarse_grid.gather(dense_x.grad(), coarse));
  cmp.grad_weight = max_abs_diff(w.grad(), sparse_weight_from_conv_transpose3d(dense_w.grad()));
  return cmp;
}

void expect_exact(const Case& c, std::uint64_t seed) {
  for (const Engine& engine : kEngines) {
    const Comparison cmp = c.transposed ? compare_transposed(c, engine, seed) : compare_conv(c, engine, seed);
    SCOPED_TRACE(c.name() + " backend " + std::to_string(static_cast<int>(engine.backend)) + " method " +
                 std::to_string(static_cast<int>(engine.method)) + " chunk " + std::to_string(engine.chunk_rows) + " gemm " + to_string(engine.gemm));
    EXPECT_GT(cmp.output_rows, 0);
    EXPECT_LE(cmp.output, kTolerance);
    EXPECT_LE(cmp.grad_features, kTolerance);
    EXPECT_LE(cmp.grad_weight, kTolerance);
  }
}

TEST(SparseConvExact, SubmanifoldKernelSizesAndDilations) {
  std::uint64_t seed = 1;
  for (int k : {1, 3, 5})
    for (int d : {1, 2, 3})
      for (int b : {1, 3}) expect_exact(Case{k, 1, d, false, b, 7, 0.3}, seed++);
}

TEST(SparseConvExact, StridedConvolutions) {
  std::uint64_t seed = 100;
  for (const auto& [k, s, d] : std::vector<std::array<int, 3>>{{2, 2, 1}, {3, 2, 1}, {2, 3, 1}, {3, 2, 2}, {2, 2, 2}, {1, 2, 1}})
    for (int b : {1, 2}) expect_exact(Case{k, s, d, false, b, 8, 0.35}, seed++);
}

TEST(SparseConvExact, TransposedConvolutions) {
  std::uint64_t seed = 200;
  for (const auto& [k, s, d] : std::vector<std::array<int, 3>>{{2, 2, 1}, {3, 2, 1}, {2, 3, 1}, {3, 2, 2}, {3, 1, 1}, {3, 1, 2}})
    for (int b : {1, 2}) expect_exact(Case{k, s, d, true, b, 8, 0.35}, seed++);
}

TEST(SparseConvExact, ManyChunksOnTwoThreads) {
  // Enough pairs for many chunks per offset, split over two threads: the no-atomics claim under test.
  const int threads = at::get_num_threads();
  at::set_num_threads(2);
  const Case c{3, 1, 1, false, 2, 14, 0.4};
  std::vector<Engine> many = {Engine{ComputeBackend::cpu_kernels, KernelMapMethod::cpu_hash, 16, CpuGemm::blas},
                              Engine{ComputeBackend::cpu_kernels, KernelMapMethod::cpu_hash, 0, CpuGemm::blas}};
  if (fused_available()) {
    many.push_back(Engine{ComputeBackend::cpu_kernels, KernelMapMethod::cpu_hash, 16, CpuGemm::fused});
    many.push_back(Engine{ComputeBackend::cpu_kernels, KernelMapMethod::cpu_hash, 0, CpuGemm::fused});
  }
  for (const Engine& engine : many) {
    SCOPED_TRACE(std::string("gemm ") + to_string(engine.gemm) + " chunk " + std::to_string(engine.chunk_rows));
    const Comparison cmp = compare_conv(c, engine, 77);
    EXPECT_GT(cmp.output_rows, 1000);
    EXPECT_LE(cmp.output, kTolerance);
    EXPECT_LE(cmp.grad_features, kTolerance);
    EXPECT_LE(cmp.grad_weight, kTolerance);
  }
  for (const Engine& engine : many) {
    const Comparison down = compare_conv(Case{2, 2, 1, false, 2, 14, 0.4}, engine, 78);
    EXPECT_LE(down.output, kTolerance);
    EXPECT_LE(down.grad_features, kTolerance);
    EXPECT_LE(down.grad_weight, kTolerance);
  }
  at::set_num_threads(threads);
}

TEST(SparseConvExact, WideChannelsCrossEveryTileShape) {
  // 37 output columns = 4 + 1 double vectors (a full and a masked column block), 20 inputs = 3 row tiles of 6
  // plus 2 in the weight gradient; the 2-thread split puts tile edges at arbitrary rows.
  const int threads = at::get_num_threads();
  at::set_num_threads(2);
  for (const Engine& engine : kEngines) {
    SCOPED_TRACE(std::string("gemm ") + to_string(engine.gemm) + " backend " + std::to_string(static_cast<int>(engine.backend)));
    for (const Case& c : {Case{3, 1, 1, false, 2, 9, 0.4}, Case{2, 2, 1, false, 1, 9, 0.4}}) {
      const Comparison cmp = compare_conv(c, engine, 91, 20, 37);
      EXPECT_GT(cmp.output_rows, 0);
      EXPECT_LE(cmp.output, kTolerance);
      EXPECT_LE(cmp.grad_features, kTolerance);
      EXPECT_LE(cmp.grad_weight, kTolerance);
    }
  }
  at::set_num_threads(threads);
}

// Forward output, feature and weight gradients of one conv on `threads` threads (float, as training runs).
std::array<at::Tensor, 3> conv_bits(const SparseConvParams& params, CpuGemm gemm, int threads) {
  const int saved = at::get_num_threads();
  at::set_num_threads(threads);
  at::manual_seed(5);
  const at::Tensor coords = random_coordinates(2, 16, 0.35, kFarOrigin, 5);
  const SparseTensor fine(coords, at::randn({coords.size(0), 48}), EngineOptions{KernelMapMethod::cpu_hash, ComputeBackend::cpu_kernels, 0, gemm});
  SparseTensor x = fine;
  if (params.transposed) x = SparseTensor(fine.manager(), params.stride, at::randn({fine.manager()->rows(params.stride), 48}));
  const at::Tensor feats = x.features().clone().requires_grad_();
  const std::int64_t volume = static_cast<std::int64_t>(params.kernel_size) * params.kernel_size * params.kernel_size;
  const at::Tensor w = at::randn({volume, 48, 40}).mul_(0.1).requires_grad_();
  const SparseTensor y = sparse_conv(x.with_features(feats), w, params);
  (y.features() * at::randn({y.rows(), 40})).sum().backward();
  at::set_num_threads(saved);
  return {y.features().detach(), feats.grad(), w.grad()};
}

TEST(SparseConvDeterminism, SameBitsForAnyThreadCount) {
  // Neither path's values depend on the task split: the feature tasks own rows, the weight-gradient tasks own
  // offsets. The blas path's centre tap is one OpenBLAS mm, so it is only required to repeat itself at a
  // fixed thread count.
  for (const SparseConvParams& params : {SparseConvParams{3, 1, 1, false}, SparseConvParams{2, 2, 1, false}, SparseConvParams{2, 2, 1, true}}) {
    SCOPED_TRACE("kernel " + std::to_string(params.kernel_size) + " stride " + std::to_string(params.stride) + (params.transposed ? " transposed" : ""));
    const auto blas_a = conv_bits(params, CpuGemm::blas, 2), blas_b = conv_bits(params, CpuGemm::blas, 2);
    for (int i = 0; i < 3; ++i) EXPECT_TRUE(at::equal(blas_a[static_cast<std::size_t>(i)], blas_b[static_cast<std::size_t>(i)])) << "blas, output " << i;
    if (!fused_available()) continue;
    const auto one = conv_bits(params, CpuGemm::fused, 1);
    for (int threads : {2, 3}) {
      const auto many = conv_bits(params, CpuGemm::fused, threads);
      for (int i = 0; i < 3; ++i)
        EXPECT_TRUE(at::equal(one[static_cast<std::size_t>(i)], many[static_cast<std::size_t>(i)])) << "fused, " << threads << " threads, output " << i;
    }
    // And the fused kernels agree with the BLAS path to float rounding.
    for (int i = 0; i < 3; ++i) {
      const double scale = blas_a[static_cast<std::size_t>(i)].abs().max().item<double>();
      EXPECT_LE(max_abs_diff(one[static_cast<std::size_t>(i)], blas_a[static_cast<std::size_t>(i)]), 1e-5 * scale) << "output " << i;
    }
  }
}

TEST(SparseConvExact, FusedWithoutAvx512IsAUsageError) {
  if (fused_available()) GTEST_SKIP() << "this CPU has AVX-512F: the fused path is available";
  EXPECT_THROW((void)resolve_cpu_gemm(CpuGemm::fused), UsageError);
}

TEST(SparseConvExact, SingleVoxelSeesOnlyTheCentreTap) {
  const at::Tensor coords = at::tensor({0, 5, -3, 2}, at::kInt).view({1, 4});
  const at::Tensor feats = at::randn({1, 2}, kDouble);
  const at::Tensor w = at::randn({27, 2, 3}, kDouble);
  const SparseTensor y = sparse_conv(SparseTensor(coords, feats), w, {});
  ASSERT_EQ(y.rows(), 1);
  EXPECT_LE(max_abs_diff(y.features(), at::mm(feats, w[13])), kTolerance);
  // Down-sampling a single voxel: one coarse voxel fed by the tap at the voxel's position in its 2^3 cell.
  const at::Tensor w2 = at::randn({8, 2, 3}, kDouble);
  const SparseTensor down = sparse_conv(SparseTensor(coords, feats), w2, SparseConvParams{2, 2, 1, false});
  ASSERT_EQ(down.rows(), 1);
  EXPECT_EQ(down.coordinates()[0][1].item<int>(), 2);
  EXPECT_EQ(down.coordinates()[0][2].item<int>(), -2);  // floor(-3 / 2)
  const int tap = (1 * 2 + 1) * 2 + 0;                  // x 5 -> 1, y -3 -> 1, z 2 -> 0
  EXPECT_LE(max_abs_diff(down.features(), at::mm(feats, w2[tap])), kTolerance);
}

TEST(SparseConvExact, EmptyTensorGivesEmptyOutputAndZeroWeightGradient) {
  for (const Engine& engine : kEngines) {
    const SparseTensor x(at::zeros({0, 4}, at::kInt), at::zeros({0, 3}, kDouble).requires_grad_(), engine.options());
    const at::Tensor w = at::randn({27, 3, 5}, kDouble).requires_grad_();
    const SparseTensor y = sparse_conv(x, w, {});
    EXPECT_EQ(y.rows(), 0);
    EXPECT_EQ(y.channels(), 5);
    const SparseTensor down = sparse_conv(x, at::randn({8, 3, 5}, kDouble), SparseConvParams{2, 2, 1, false});
    EXPECT_EQ(down.rows(), 0);
    y.features().sum().backward();
    EXPECT_EQ(w.grad().abs().sum().item<double>(), 0.0);
  }
}

TEST(SparseConvExact, BadWeightsAndParametersAreRejected) {
  const at::Tensor coords = random_coordinates(1, 4, 0.5, {0, 0, 0}, 3);
  const SparseTensor t(coords, at::randn({coords.size(0), 3}, kDouble));
  try {
    (void)sparse_conv(t, at::randn({27, 4, 5}, kDouble), {});
    FAIL() << "expected a weight shape error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("[27, 3, C_out]"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)sparse_conv(t, at::randn({27, 3, 5}, at::kFloat), {}), Error);            // dtype mismatch
  EXPECT_THROW((void)sparse_conv(t, at::randn({64, 3, 5}, kDouble), SparseConvParams{4, 1, 1, false}), UsageError);  // even submanifold
  EXPECT_THROW((void)sparse_conv(t, at::randn({8, 3, 5}, kDouble), SparseConvParams{2, 2, 1, true}), UsageError);   // no finer set
  EXPECT_THROW((void)sparse_conv(t, at::randn({27, 3, 5}, kDouble), SparseConvParams{3, 0, 1, false}), UsageError);
}

}  // namespace
}  // namespace psa::trainer
