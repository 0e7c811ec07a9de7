#pragma once
// The coordinate manager owns every coordinate set of one batch (one per tensor stride) and the kernel maps
// between them. Each level's coordinates, its row lookup and each (input stride, output stride, kernel size,
// dilation) kernel map are built once, on first use, and shared by every tensor and convolution of the batch.
#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>

#include "psa/trainer/coordinate_index.hpp"
#include "psa/trainer/kernel_map.hpp"

namespace psa::trainer {

enum class ComputeBackend {
  automatic,    // cpu_kernels for CPU tensors, tensor_ops on any other device
  cpu_kernels,  // hand-written gather/scatter on raw pointers with torch::mm for the GEMM (CPU only)
  tensor_ops,   // index_select / mm / index_add_: device-agnostic; the CUDA path (there are no hand-written GPU kernels)
};

// The GEMM inside the CPU kernels.
enum class CpuGemm {
  automatic,  // fused where the CPU has AVX-512, else blas
  fused,      // our AVX-512 row kernels: gather, multiply and scatter-add in one pass, no BLAS call (needs AVX-512F)
  blas,       // gather into scratch rows, torch::mm (OpenBLAS), scatter-add
};

struct EngineOptions {
  KernelMapMethod map_method = KernelMapMethod::automatic;  // how lookups and kernel maps are built
  ComputeBackend backend = ComputeBackend::automatic;       // how convolutions and pooling compute
  std::int64_t chunk_rows = 0;  // CPU kernels: pairs per gather/GEMM/scatter chunk; 0 = sized for a 1 MiB L2
  CpuGemm cpu_gemm = CpuGemm::automatic;  // CPU kernels: which GEMM (fused AVX-512 rows or OpenBLAS)
};

// The CPU GEMM `requested` resolves to on this machine; fused without AVX-512 throws psa::UsageError.
CpuGemm resolve_cpu_gemm(CpuGemm requested);
const char* to_string(CpuGemm gemm);

// True when `options` select the raw-pointer CPU kernels for tensors on `device`.
bool uses_cpu_kernels(const EngineOptions& options, const c10::Device& device);

class CoordinateManager {
 public:
  // `coordinates`: [N, 4] integer (batch, x, y, z) rows at tensor stride 1, on the device the features will use.
  // Rows keep their order. Throws psa::Error for a bad shape, a negative batch index, values outside int32 or a
  // duplicate row (naming it).
  explicit CoordinateManager(const at::Tensor& coordinates, EngineOptions options = {});

  // Coordinates of the set at `stride` (a multiple of an existing stride, usually a power of two): the unique
  // floor(c / stride) of the stride-1 set, in ascending (batch, x, y, z) order, built on first use.
  at::Tensor coordinates(int stride);
  std::int64_t rows(int stride);
  bool has_stride(int stride) const;
  // Number of batch entries: max batch index + 1 (0 for an empty set).
  std::int64_t batch_size() const { return batch_size_; }

  // The map for `key`, built on first use. Transposed convolutions ask for the map of the strided convolution
  // they invert and walk it backwards, so both share it.
  std::shared_ptr<const KernelMap> kernel_map(const KernelMapKey& key);
  // How many kernel maps have been built (not fetched from the cache): for cache tests and benchmarks.
  std::int64_t kernel_maps_built() const;

  const EngineOptions& options() const { return options_; }
  c10::Device device() const { return device_; }
  // Resolved backend for this manager's device.
  bool use_cpu_kernels() const;

 private:
  struct Level {
    at::Tensor coordinates;                  // [rows, 4] int32
    std::shared_ptr<CoordinateIndex> index;  // built on first lookup
  };
  Level& level_locked(int stride);
  const CoordinateIndex& index_locked(int stride);

  EngineOptions options_;
  c10::Device device_;
  std::int64_t batch_size_ = 0;
  mutable std::mutex mutex_;
  std::map<int, Level> levels_;
  std::map<KernelMapKey, std::shared_ptr<const KernelMap>> maps_;
  std::int64_t maps_built_ = 0;
};

}  // namespace psa::trainer
