// The GPU path of the sparse engine: for CUDA tensors the automatic choices must be the device-agnostic ones
// (sorted-search kernel maps, tensor-op gather/scatter), and a MinkUNet forward/backward on CUDA must match the
// CPU kernels. The CUDA comparison skips without a GPU (scripts/gpu_check.sh runs it on one).
#include <ATen/ATen.h>
#include <ATen/Context.h>
#include <gtest/gtest.h>

#include "../trainer_test_util.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/coordinate_index.hpp"
#include "psa/trainer/coordinate_manager.hpp"
#include "psa/trainer/minkunet.hpp"

namespace psa::trainer {
namespace {

TEST(CudaEngine, AutomaticChoicesAvoidCpuOnlyCode) {
  const c10::Device cuda(c10::kCUDA, 0), cpu(c10::kCPU);
  EXPECT_EQ(resolve_kernel_map_method(KernelMapMethod::automatic, cuda), KernelMapMethod::sorted_search);
  EXPECT_EQ(resolve_kernel_map_method(KernelMapMethod::automatic, cpu), KernelMapMethod::cpu_hash);
  EXPECT_THROW(resolve_kernel_map_method(KernelMapMethod::cpu_hash, cuda), UsageError);
  EXPECT_FALSE(uses_cpu_kernels(EngineOptions{}, cuda));
  EXPECT_TRUE(uses_cpu_kernels(EngineOptions{}, cpu));
}

TEST(CudaEngine, MinkUNetOnCudaMatchesCpu) {
  if (!at::hasCUDA()) GTEST_SKIP() << "no CUDA device in this process (docs/gpu.md: scripts/gpu_check.sh)";
  at::manual_seed(11);
  MinkUNet cpu_net(MinkUNetConfig::tiny()), gpu_net(MinkUNetConfig::tiny());
  {
    at::NoGradGuard no_grad;
    const auto src = cpu_net->named_parameters(), dst = gpu_net->named_parameters();
    for (const auto& p : src) dst[p.key()].copy_(p.value());
  }
  gpu_net->to(c10::Device(c10::kCUDA));
  cpu_net->train();
  gpu_net->train();
  const at::Tensor coords = test_util::random_coordinates(2, 24, 0.08, {-5, 3, -7}, 5);
  const at::Tensor feats = at::randn({coords.size(0), 4});
  const at::Tensor weights = at::randn({coords.size(0), cpu_net->output_channels()});
  const SparseTensor cpu_in(coords, feats), gpu_in(coords.cuda(), feats.cuda());
  EXPECT_FALSE(gpu_in.manager()->use_cpu_kernels());
  const at::Tensor cpu_out = cpu_net->forward(cpu_in).features(), gpu_out = gpu_net->forward(gpu_in).features();
  ASSERT_EQ(cpu_out.sizes(), gpu_out.sizes());
  EXPECT_LT((gpu_out.cpu() - cpu_out).abs().max().item<double>(), 1e-3);
  (cpu_out * weights).sum().backward();
  (gpu_out * weights.cuda()).sum().backward();
  const auto cp = cpu_net->named_parameters(), gp = gpu_net->named_parameters();
  for (const auto& p : cp) {
    const at::Tensor g = gp[p.key()].grad();
    ASSERT_TRUE(g.defined()) << p.key();
    const double scale = 1 + p.value().grad().abs().max().item<double>();
    EXPECT_LT((g.cpu() - p.value().grad()).abs().max().item<double>() / scale, 1e-3) << p.key();
  }
}

}  // namespace
}  // namespace psa::trainer
