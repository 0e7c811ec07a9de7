// Benchmark of the sparse-convolution engine on a real KITTI scan (docs/sparse-engine.md):
//   - kernel-map build time for both lookup methods (CPU hash, sorted keys + searchsorted);
//   - one 3^3 submanifold conv, C_in = C_out = C: forward and backward ms and GFLOP/s counted from the kernel
//     map's real pairs, beside torch::mm's GFLOP/s for the same FLOPs measured in the same run;
//   - MinkUNet forward and forward+backward on a scan capped at --net-voxels voxels.
// Every number is the median of --repeats runs after a warm-up. The machine is shared: the load average is
// printed before and after.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <torch/csrc/autograd/autograd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/common/stopwatch.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/sparse_conv.hpp"
#include "psa/trainer/voxelize.hpp"

namespace {

using namespace psa::trainer;

psa::PointCloud read_kitti_bin(const std::string& path) {
  const std::string bytes = psa::read_file(path);
  if (bytes.size() % 16 != 0) throw psa::Error("file size " + std::to_string(bytes.size()) + " is not a multiple of 16", {path, ""});
  psa::PointCloud cloud;
  const std::size_t n = bytes.size() / 16;
  cloud.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    float r[4];
    std::memcpy(r, bytes.data() + i * 16, 16);
    cloud.push_back(r[0], r[1], r[2], r[3]);
  }
  return cloud;
}


// Median of `repeats` timed runs of `body` after `warmup` untimed ones.
template <class Body>
double median_ms(int repeats, int warmup, Body&& body) {
  return psa::time_runs(repeats, warmup, body).median_ms;
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

std::string json_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// Multiply-add FLOPs of one MinkUNet forward (2 per real pair and channel pair), from the kernel maps the
// forward pass left in `m`. Mirrors minkunet.cpp's layer list; BN/ReLU/concat are not counted.
double minkunet_forward_flops(const MinkUNetConfig& c, CoordinateManager& m) {
  const auto pairs = [&](int in_stride, int out_stride, int k) { return static_cast<double>(m.kernel_map({in_stride, out_stride, k, 1})->pairs()); };
  const auto& w = c.widths;
  double f = 0;
  const auto residual = [&](int stride, int in, int out) {
    f += 2 * pairs(stride, stride, 3) * (in * out + out * out);
    if (in != out) f += 2 * pairs(stride, stride, 1) * in * out;
  };
  f += 2 * pairs(1, 1, 3) * (c.in_channels * w[0] + w[0] * w[0]);
  int ch = w[0];
  for (int i = 0; i < 4; ++i) {
    const int s = 1 << i;
    f += 2 * pairs(s, 2 * s, 2) * ch * ch;
    for (int b = 0; b < c.blocks[static_cast<std::size_t>(i)]; ++b) {
      residual(2 * s, ch, w[static_cast<std::size_t>(i + 1)]);
      ch = w[static_cast<std::size_t>(i + 1)];
    }
  }
  for (int i = 0; i < 4; ++i) {
    const int s = 16 >> (i + 1);  // output stride of up stage i
    const int out = w[static_cast<std::size_t>(5 + i)], skip = w[static_cast<std::size_t>(3 - i)];
    f += 2 * pairs(s, 2 * s, 2) * ch * out;
    ch = out + skip;
    for (int b = 0; b < c.blocks[static_cast<std::size_t>(4 + i)]; ++b) {
      residual(s, ch, out);
      ch = out;
    }
  }
  return f;
}

struct BenchOptions {
  std::string frame = "../shared/data/real/semkitti_00_000000.bin";
  double voxel = 0.1;
  int repeats = 7;
  std::vector<int> channels = {32, 64, 128};
  std::vector<int> threads = {1, 2};
  std::int64_t net_voxels = 20000;
  std::string json_path;
  std::int64_t chunk_rows = 0;
  bool default_allocator = false, skip_tensor_ops = false, skip_net = false;
  std::string gemm_name = "automatic";
};

void add_options(CLI::App& app, BenchOptions& o) {
  app.add_option("--frame", o.frame, "KITTI .bin scan (float32 x, y, z, intensity)");
  app.add_option("--voxel", o.voxel, "voxel size in metres");
  app.add_option("--repeats", o.repeats, "timed runs per number (median reported)");
  app.add_option("--channels", o.channels, "C_in = C_out values for the single-conv benchmark")->delimiter(',');
  app.add_option("--threads", o.threads, "intra-op thread counts to run")->delimiter(',');
  app.add_option("--net-voxels", o.net_voxels, "voxel cap for the MinkUNet scan");
  app.add_option("--json", o.json_path, "also write the numbers as JSON here");
  app.add_option("--chunk-rows", o.chunk_rows, "pairs per CPU-kernel chunk (0 = sized for L2)");
  app.add_option("--gemm", o.gemm_name, "CPU GEMM: automatic, fused (AVX-512 row kernels) or blas (gather + OpenBLAS)")
      ->check(CLI::IsMember({"automatic", "fused", "blas"}));
  app.add_flag("--default-allocator", o.default_allocator, "leave glibc malloc as it is (fresh tensors page-fault)");
  app.add_flag("--skip-tensor-ops", o.skip_tensor_ops, "do not time the device-agnostic tensor-op path");
  app.add_flag("--skip-net", o.skip_net, "do not time MinkUNet");
}

// The scan, voxelised once, and what every section shares.
struct BenchScene {
  const BenchOptions& o;
  EngineOptions engine;
  psa::PointCloud cloud;
  VoxelizeParams vp;
  Voxelization vox;
  VoxelBatch batch;
  at::Tensor coords;
  std::int64_t n = 0;  // voxels
  std::ostringstream json;
};

// Kernel-map build: a fresh manager each run, so the stride-1 lookup is built too. Returns the 3^3 pair count.
std::int64_t time_kernel_maps(BenchScene& s) {
  const KernelMapKey sub3{1, 1, 3, 1};
  std::int64_t pairs = 0;
  s.json << ", \"kernel_map\": {";
  for (const auto& [method, name] : {std::pair{KernelMapMethod::cpu_hash, "cpu_hash"}, std::pair{KernelMapMethod::sorted_search, "sorted_search"}}) {
    const double total = median_ms(s.o.repeats, 1, [&] {
      CoordinateManager m(s.coords, EngineOptions{method, ComputeBackend::automatic, 0});
      pairs = m.kernel_map(sub3)->pairs();
    });
    CoordinateManager m(s.coords, EngineOptions{method, ComputeBackend::automatic, 0});
    const double lookup = median_ms(s.o.repeats, 1, [&] { (void)build_coordinate_index(s.coords, method); });
    const CoordinateIndex index = build_coordinate_index(s.coords, method);
    const double map_only = median_ms(s.o.repeats, 1, [&] { (void)build_kernel_map(index, s.coords, sub3); });
    std::printf("kernel map 3^3 (%s): %.2f ms total = lookup %.2f ms + map %.2f ms; %lld pairs (%.2f per voxel)\n", name, total, lookup, map_only,
                static_cast<long long>(pairs), static_cast<double>(pairs) / static_cast<double>(s.n));
    s.json << (method == KernelMapMethod::cpu_hash ? "" : ", ") << "\"" << name << "\": {\"total_ms\": " << json_number(total)
           << ", \"lookup_ms\": " << json_number(lookup) << ", \"map_ms\": " << json_number(map_only) << "}";
  }
  s.json << ", \"pairs\": " << pairs << "}";
  return pairs;
}

// One 3^3 submanifold conv of width c: forward, backward, torch::mm on the same FLOPs, and the tensor-op path.
// Returns forward + backward ms.
double time_conv(BenchScene& s, int c, std::int64_t pairs, bool first) {
  const KernelMapKey sub3{1, 1, 3, 1};
  const int repeats = s.o.repeats;
  const double flops = 2.0 * static_cast<double>(pairs) * c * c;
  at::manual_seed(1);
  const at::Tensor x0 = at::randn({s.n, c});
  const at::Tensor w = at::randn({27, c, c}).mul_(0.05).requires_grad_();
  const at::Tensor x = x0.clone().requires_grad_();
  const SparseTensor input = s.batch.tensor.with_features(x);
  (void)input.manager()->kernel_map(sub3);
  const double fwd = median_ms(repeats, 2, [&] {
    at::NoGradGuard no_grad;
    (void)sparse_conv(input, w, {});
  });
  const SparseTensor y = sparse_conv(input, w, {});
  const at::Tensor grad = at::randn({s.n, c});
  const double bwd = median_ms(repeats, 2, [&] {
    (void)torch::autograd::grad({y.features()}, {x, w}, {grad}, /*retain_graph=*/true);
  });
  // torch::mm on the same FLOPs: (pairs x C)(C x C) into a reused output.
  const at::Tensor a = at::randn({pairs, c}), b = at::randn({c, c});
  at::Tensor out = at::empty({pairs, c});
  const double mm = median_ms(repeats, 2, [&] { at::mm_out(out, a, b); });
  double tensor_ops = 0;
  if (!s.o.skip_tensor_ops) {
    const SparseTensor slow(s.coords, x0, EngineOptions{KernelMapMethod::cpu_hash, ComputeBackend::tensor_ops, 0});
    (void)slow.manager()->kernel_map(sub3);
    tensor_ops = median_ms(std::max(3, repeats / 2), 1, [&] {
      at::NoGradGuard no_grad;
      (void)sparse_conv(slow, w, {});
    });
  }
  const double fwd_gflops = flops / fwd / 1e6, bwd_gflops = 2 * flops / bwd / 1e6, mm_gflops = flops / mm / 1e6;
  std::printf("conv 3^3 C=%3d: forward %7.2f ms (%6.1f GFLOP/s, %3.0f%% of mm)  backward %7.2f ms (%6.1f GFLOP/s)  mm %6.2f ms (%6.1f GFLOP/s)",
              c, fwd, fwd_gflops, 100 * fwd_gflops / mm_gflops, bwd, bwd_gflops, mm, mm_gflops);
  if (!s.o.skip_tensor_ops) std::printf("  tensor-op path forward %7.2f ms", tensor_ops);
  std::printf("\n");
  s.json << (first ? "" : ", ") << "{\"channels\": " << c << ", \"forward_ms\": " << json_number(fwd) << ", \"forward_gflops\": " << json_number(fwd_gflops)
         << ", \"backward_ms\": " << json_number(bwd) << ", \"backward_gflops\": " << json_number(bwd_gflops) << ", \"mm_ms\": " << json_number(mm)
         << ", \"mm_gflops\": " << json_number(mm_gflops) << ", \"forward_fraction_of_mm\": " << json_number(fwd_gflops / mm_gflops)
         << ", \"tensor_ops_forward_ms\": " << json_number(tensor_ops) << "}";
  return fwd + bwd;
}

// MinkUNet forward and forward + backward on the scan capped at --net-voxels; returns forward + backward ms.
double time_minkunet(BenchScene& s) {
  VoxelizeParams capped = s.vp;
  capped.max_voxels = s.o.net_voxels;
  const Voxelization small = voxelize(s.cloud, capped);
  MinkUNet net(MinkUNetConfig::reference());
  net->train();
  const auto options = at::TensorOptions().dtype(at::kFloat);
  const double forward_ms = median_ms(std::max(3, s.o.repeats / 2), 1, [&] {
    at::NoGradGuard no_grad;
    const VoxelBatch b = make_voxel_batch({&small}, options, s.engine);
    (void)net->forward(b.tensor);
  });
  const double step_ms = median_ms(std::max(3, s.o.repeats / 2), 1, [&] {
    const VoxelBatch b = make_voxel_batch({&small}, options, s.engine);
    const SparseTensor out = net->forward(b.tensor);
    out.features().square().mean().backward();
  });
  const VoxelBatch probe = make_voxel_batch({&small}, options, s.engine);
  {
    at::NoGradGuard no_grad;
    (void)net->forward(probe.tensor);
  }
  const double gflop = minkunet_forward_flops(net->config(), *probe.tensor.manager()) / 1e9;
  std::printf("MinkUNet (%.2f M params) on %lld voxels (%.1f GFLOP forward): forward %.1f ms (%.1f GFLOP/s), forward+backward %.1f ms (%.1f GFLOP/s); "
              "coordinate levels and kernel maps included\n",
              static_cast<double>(net->parameter_count()) / 1e6, static_cast<long long>(small.voxels()), gflop, forward_ms, gflop / forward_ms * 1e3,
              step_ms, 3 * gflop / step_ms * 1e3);
  std::printf("  levels (stride: voxels, 3^3 pairs per voxel):");
  for (int st = 1; st <= 16; st *= 2)
    std::printf(" %d: %lld, %.2f;", st, static_cast<long long>(probe.tensor.manager()->rows(st)),
                static_cast<double>(probe.tensor.manager()->kernel_map({st, st, 3, 1})->pairs()) / static_cast<double>(probe.tensor.manager()->rows(st)));
  std::printf("\n");
  s.json << ", \"minkunet\": {\"voxels\": " << small.voxels() << ", \"forward_gflop\": " << json_number(gflop)
         << ", \"forward_ms\": " << json_number(forward_ms) << ", \"forward_backward_ms\": " << json_number(step_ms) << "}";
  return step_ms;
}

// Speed-ups against the first thread count, forward + backward, all measured in this run.
void print_speedups(const BenchOptions& o, const std::vector<std::pair<int, std::vector<double>>>& summary) {
  std::printf("\nforward + backward speed-up over %d thread(s), this run:\n", summary.front().first);
  for (std::size_t i = 1; i < summary.size(); ++i) {
    std::printf("  %d threads:", summary[i].first);
    for (std::size_t k = 0; k < summary[i].second.size(); ++k) {
      const bool net = !o.skip_net && k + 1 == summary[i].second.size();
      std::printf(" %s %.2fx", net ? "MinkUNet" : ("conv C=" + std::to_string(o.channels[k])).c_str(), summary.front().second[k] / summary[i].second[k]);
    }
    std::printf("\n");
  }
}

void run_bench(const BenchOptions& o) {
  if (!o.default_allocator) keep_freed_memory_for_reuse();
  const CpuGemm gemm = resolve_cpu_gemm(o.gemm_name == "fused" ? CpuGemm::fused : o.gemm_name == "blas" ? CpuGemm::blas : CpuGemm::automatic);
  BenchScene s{o, EngineOptions{KernelMapMethod::automatic, ComputeBackend::automatic, o.chunk_rows, gemm}, read_kitti_bin(o.frame), {}, {}, {}, {}, 0, {}};
  s.vp.voxel_size = o.voxel;
  s.vox = voxelize(s.cloud, s.vp);
  s.batch = make_voxel_batch({&s.vox}, at::TensorOptions().dtype(at::kFloat), s.engine);
  s.coords = s.batch.tensor.coordinates();
  s.n = s.vox.voxels();
  s.json << "{\"frame\": \"" << o.frame << "\", \"points\": " << s.cloud.size() << ", \"voxels\": " << s.n << ", \"voxel_size\": " << o.voxel
         << ", \"repeats\": " << o.repeats << ", \"allocator\": \"" << (o.default_allocator ? "glibc default" : "keep_freed_memory_for_reuse")
         << "\", \"load_before\": \"" << load_average() << "\", \"runs\": [";
  std::printf("frame %s: %zu points -> %lld voxels at %.3g m; CPU GEMM %s; load average %s\n", o.frame.c_str(), s.cloud.size(),
              static_cast<long long>(s.n), o.voxel, to_string(gemm), load_average().c_str());
  // Per thread count: each conv width's forward + backward, and MinkUNet's forward + backward (the summary).
  std::vector<std::pair<int, std::vector<double>>> summary;
  for (std::size_t ti = 0; ti < o.threads.size(); ++ti) {
    set_compute_threads(o.threads[ti]);
    std::printf("\n== %d thread(s) ==\n", compute_threads());
    summary.emplace_back(o.threads[ti], std::vector<double>{});
    s.json << (ti == 0 ? "" : ", ") << "{\"threads\": " << o.threads[ti];
    const std::int64_t pairs = time_kernel_maps(s);
    s.json << ", \"conv\": [";
    for (std::size_t ci = 0; ci < o.channels.size(); ++ci) summary.back().second.push_back(time_conv(s, o.channels[ci], pairs, ci == 0));
    s.json << "]";
    if (!o.skip_net) summary.back().second.push_back(time_minkunet(s));
    s.json << "}";
  }
  s.json << "], \"load_after\": \"" << load_average() << "\"}\n";
  print_speedups(o, summary);
  std::printf("\nload average after: %s\n", load_average().c_str());
  if (!o.json_path.empty()) psa::write_file_atomic(o.json_path, s.json.str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Sparse-convolution engine benchmark"};
  BenchOptions o;
  add_options(app, o);
  CLI11_PARSE(app, argc, argv);
  try {
    run_bench(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_sparse_conv: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
