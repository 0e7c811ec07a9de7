// The convolution operator: a custom autograd Function over a kernel map with three compute paths.
//
// CPU kernels split the work into tasks that threads take from a shared counter (a thread the OS deschedules
// on a shared machine delays only its current task). Feature tasks own contiguous rows of the output (forward)
// or of the input (feature gradient) and walk every offset's pairs that write into them (binary search: pairs
// are sorted by written row within an offset), so no two tasks write one row and no atomics are needed.
// Weight-gradient tasks own one offset each and run its pairs in stored order. No value depends on how the
// work was split, so the results are the same for any thread count.
//   fused (default where the CPU has AVX-512): our row kernels (kernels/row_gemm.hpp) read the input rows
//     through the pair indices, multiply and add into the written rows in one pass, with no BLAS call and no
//     scratch copies. Each output value is one fixed chain of fused multiply-adds.
//   blas: gather a chunk of rows into per-thread scratch, torch::mm (OpenBLAS, single-threaded inside the
//     region), scatter-add; the centre tap of a submanifold map is one multi-threaded mm.
//
// Tensor ops: index_select -> mm -> index_add_ per offset. Slow on CPU in torch 1.13 (index_add_ is a serial
// loop) but device-agnostic, which makes it the CUDA path until CUDA gather/scatter kernels exist.
#include "psa/trainer/sparse_conv.hpp"

#include <ATen/Dispatch.h>
#include <ATen/Parallel.h>
#include <ATen/ops/addmm.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/mm.h>
#include <ATen/ops/zeros.h>
#include <sys/mman.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>

#include "cpu_tasks.hpp"
#include "kernels/row_gemm.hpp"
#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

// Per-thread scratch memory that only grows: fresh pages cost about 10 us each to fault in (measured on a virtual machine), so
// reusing them is what makes the gathers cheap.
class Scratch {
 public:
  ~Scratch() { std::free(data_); }
  template <typename T>
  T* get(std::int64_t elements) {
    const auto bytes = static_cast<std::size_t>(elements) * sizeof(T);
    if (bytes > capacity_) {
      std::free(data_);
      constexpr std::size_t kHugePage = std::size_t{2} << 20;
      capacity_ = (bytes + kHugePage - 1) / kHugePage * kHugePage;
      data_ = std::aligned_alloc(kHugePage, capacity_);
      if (!data_) throw Error("cannot allocate " + std::to_string(capacity_) + " bytes of convolution scratch memory");
      ::madvise(data_, capacity_, MADV_HUGEPAGE);
    }
    return static_cast<T*>(data_);
  }

 private:
  void* data_ = nullptr;
  std::size_t capacity_ = 0;
};

thread_local Scratch tls_gather_a, tls_gather_b, tls_product;

// Rows per chunk: the gathered input and the product of one chunk take about half of a 1 MiB L2.
std::int64_t chunk_rows_for(std::int64_t requested, std::int64_t cin, std::int64_t cout, std::size_t element) {
  if (requested > 0) return requested;
  const auto rows = static_cast<std::int64_t>((std::size_t{512} << 10) / (static_cast<std::size_t>(cin + cout) * element));
  return std::clamp<std::int64_t>(rows, 128, 8192);
}

template <typename T>
void gather_rows(const T* src, std::int64_t channels, const std::int64_t* index, std::int64_t n, T* dst) {
  for (std::int64_t r = 0; r < n; ++r) std::memcpy(dst + r * channels, src + index[r] * channels, static_cast<std::size_t>(channels) * sizeof(T));
}

template <typename T>
void scatter_add_rows(const T* src, std::int64_t channels, const std::int64_t* index, std::int64_t n, T* dst) {
  for (std::int64_t r = 0; r < n; ++r) {
    T* __restrict out = dst + index[r] * channels;
    const T* __restrict in = src + r * channels;
    for (std::int64_t c = 0; c < channels; ++c) out[c] += in[c];
  }
}

at::Tensor wrap(void* data, std::int64_t rows, std::int64_t cols, const at::TensorOptions& options) {
  return at::from_blob(data, {rows, cols}, options);
}

// One way through a map: the rows each pair reads and writes, sorted by the written row within every offset.
struct Walk {
  const std::int64_t* read;   // per pair, the row read
  const std::int64_t* write;  // per pair, the row written; ascending within each offset
  std::int64_t write_rows;    // rows of the written side
};

// Walks that write map outputs use the output-sorted pairs, walks that write map inputs the input-sorted ones.
Walk walk_writing(const KernelMap& map, bool write_outputs) {
  if (write_outputs) return {map.in_index.data_ptr<std::int64_t>(), map.out_index.data_ptr<std::int64_t>(), map.out_rows};
  return {map.out_index_by_in.data_ptr<std::int64_t>(), map.in_index_by_in.data_ptr<std::int64_t>(), map.in_rows};
}

using cpu_tasks::row_task_count;
using cpu_tasks::run_tasks;

struct PairRange {
  std::int64_t first = 0, last = 0;  // pair indices [first, last) of one offset
};

// The pairs of offset k whose written row lies in [row0, row1) (pairs are sorted by written row per offset).
PairRange pairs_writing(const KernelMap& map, const Walk& walk, std::int64_t k, std::int64_t row0, std::int64_t row1) {
  const std::int64_t* first = walk.write + map.offset_begin[static_cast<std::size_t>(k)];
  const std::int64_t* last = walk.write + map.offset_begin[static_cast<std::size_t>(k + 1)];
  const std::int64_t lo = std::lower_bound(first, last, row0) - walk.write;
  return {lo, std::lower_bound(walk.write + lo, last, row1) - walk.write};
}

// Offsets with pairs, largest first, so the longest weight-gradient tasks start first and the row tasks fill in.
std::vector<std::int64_t> offsets_by_size(const KernelMap& map) {
  std::vector<std::int64_t> order;
  for (std::int64_t k = 0; k < map.kernel_volume; ++k)
    if (map.pairs_at(k) > 0) order.push_back(k);
  std::stable_sort(order.begin(), order.end(), [&](std::int64_t a, std::int64_t b) { return map.pairs_at(a) > map.pairs_at(b); });
  return order;
}

// ---- blas: gather into scratch rows, torch::mm (OpenBLAS, one thread inside the region), scatter-add ----

// Runs body(k, first_pair, pair_count) over chunks of every non-identity offset's pairs writing [row0, row1).
template <typename Body>
void for_each_chunk_writing(const KernelMap& map, const Walk& walk, std::int64_t chunk, std::int64_t row0, std::int64_t row1, const Body& body) {
  for (std::int64_t k = 0; k < map.kernel_volume; ++k) {
    if (k == map.identity_offset) continue;
    const PairRange range = pairs_writing(map, walk, k, row0, row1);
    for (std::int64_t r = range.first; r < range.last; r += chunk) body(k, r, std::min(chunk, range.last - r));
  }
}

// y[write] += x[read] * w_k over every non-identity offset; `y` already holds the identity tap.
template <typename T>
void propagate_blas(const at::Tensor& x, const at::Tensor& w, const KernelMap& map, MapDirection direction, std::int64_t chunk_rows, at::Tensor& y) {
  const Walk walk = walk_writing(map, direction == MapDirection::forward);
  const std::int64_t cin = x.size(1), cout = w.size(2);
  const std::int64_t chunk = chunk_rows_for(chunk_rows, cin, cout, sizeof(T));
  const T* xp = x.data_ptr<T>();
  T* yp = y.data_ptr<T>();
  const at::TensorOptions options = x.options();
  std::vector<at::Tensor> w_k;
  for (std::int64_t k = 0; k < map.kernel_volume; ++k) w_k.push_back(w.select(0, k));
  const std::int64_t tasks = row_task_count(walk.write_rows);
  run_tasks(tasks, [&](std::int64_t, std::int64_t t) {
    const std::int64_t row0 = walk.write_rows * t / tasks, row1 = walk.write_rows * (t + 1) / tasks;
    for_each_chunk_writing(map, walk, chunk, row0, row1, [&](std::int64_t k, std::int64_t r0, std::int64_t m) {
      T* g = tls_gather_a.get<T>(chunk * cin);
      T* o = tls_product.get<T>(chunk * cout);
      gather_rows(xp, cin, walk.read + r0, m, g);
      at::Tensor product = wrap(o, m, cout, options);
      at::mm_out(product, wrap(g, m, cin, options), w_k[static_cast<std::size_t>(k)]);
      scatter_add_rows(o, cout, walk.write + r0, m, yp);
    });
  });
}

// Backward of propagate_blas. Feature gradient: grad_x[read] += grad_y[write] * w_k^T, in tasks of x rows.
// Weight gradient: grad_w[k] += x[read]^T grad_y[write], one task per offset over its pairs in a fixed chunk
// order, so it does not depend on the thread count or on which thread ran what.
template <typename T>
void propagate_backward_blas(const at::Tensor& x, const at::Tensor& w, const at::Tensor& grad_y, const KernelMap& map, MapDirection direction,
                             std::int64_t chunk_rows, at::Tensor* grad_x, at::Tensor* grad_w) {
  const Walk to_x = walk_writing(map, direction == MapDirection::transposed);  // reads grad_y rows, writes x rows
  const Walk forward = walk_writing(map, direction == MapDirection::forward);  // reads x rows, writes grad_y rows
  const std::int64_t cin = x.size(1), cout = w.size(2);
  const std::int64_t chunk = chunk_rows_for(chunk_rows, cin, cout, sizeof(T));
  const T* xp = x.data_ptr<T>();
  const T* gyp = grad_y.data_ptr<T>();
  T* gxp = grad_x ? grad_x->data_ptr<T>() : nullptr;
  const at::TensorOptions options = x.options();
  std::vector<at::Tensor> wt_k;
  if (grad_x) {
    const at::Tensor w_t = w.transpose(1, 2).contiguous();  // [K, cout, cin]
    for (std::int64_t k = 0; k < map.kernel_volume; ++k) wt_k.push_back(w_t.select(0, k));
  }
  std::vector<std::int64_t> weight_offsets;
  if (grad_w)
    for (std::int64_t k : offsets_by_size(map))
      if (k != map.identity_offset) weight_offsets.push_back(k);
  const auto weight_tasks = static_cast<std::int64_t>(weight_offsets.size());
  const std::int64_t row_tasks = grad_x ? row_task_count(to_x.write_rows) : 0;
  run_tasks(weight_tasks + row_tasks, [&](std::int64_t, std::int64_t t) {
    if (t < weight_tasks) {
      const std::int64_t k = weight_offsets[static_cast<std::size_t>(t)];
      at::Tensor grad_w_k = grad_w->select(0, k);
      for (std::int64_t r0 = map.offset_begin[static_cast<std::size_t>(k)], end = map.offset_begin[static_cast<std::size_t>(k + 1)]; r0 < end; r0 += chunk) {
        const std::int64_t m = std::min(chunk, end - r0);
        T* gy = tls_gather_a.get<T>(chunk * cout);
        T* gx = tls_gather_b.get<T>(chunk * cin);
        gather_rows(gyp, cout, forward.write + r0, m, gy);
        gather_rows(xp, cin, forward.read + r0, m, gx);
        grad_w_k.addmm_(wrap(gx, m, cin, options).t(), wrap(gy, m, cout, options));
      }
      return;
    }
    const std::int64_t task = t - weight_tasks;
    const std::int64_t row0 = to_x.write_rows * task / row_tasks, row1 = to_x.write_rows * (task + 1) / row_tasks;
    for_each_chunk_writing(map, to_x, chunk, row0, row1, [&](std::int64_t k, std::int64_t r0, std::int64_t m) {
      T* gy = tls_gather_a.get<T>(chunk * cout);
      gather_rows(gyp, cout, to_x.read + r0, m, gy);
      T* product = tls_product.get<T>(chunk * cin);
      at::Tensor product_view = wrap(product, m, cin, options);
      at::mm_out(product_view, wrap(gy, m, cout, options), wt_k[static_cast<std::size_t>(k)]);
      scatter_add_rows(product, cin, to_x.write + r0, m, gxp);
    });
  });
}

// ---- fused: our AVX-512 row kernels read the rows, multiply and add into the written rows in one pass ----

// Rows [row0, row1) of `out` (width n) start from the identity tap (or zero) and add every other offset's pairs
// that write them, in offset order: `in` has rows of width k, `w` holds one [k, n] slice per offset. Each row's
// value is a fixed sequence of operations, whatever the task split. Used by the forward (x -> y) and by the
// feature gradient (grad_y -> grad_x with the transposed slices).
template <typename T>
void accumulate_rows(const KernelMap& map, const Walk& walk, std::int64_t row0, std::int64_t row1, const T* in, std::int64_t k, const T* w,
                     std::int64_t n, T* out) {
  const std::int64_t id = map.identity_offset;
  if (id >= 0)
    kernels::gemm_rows_avx512<T>(row1 - row0, n, k, in + row0 * k, k, nullptr, w + id * k * n, n, out + row0 * n, n, nullptr, false);
  else
    std::memset(out + row0 * n, 0, static_cast<std::size_t>((row1 - row0) * n) * sizeof(T));
  for (std::int64_t offset = 0; offset < map.kernel_volume; ++offset) {
    if (offset == id) continue;
    const PairRange r = pairs_writing(map, walk, offset, row0, row1);
    if (r.last > r.first)
      kernels::gemm_rows_avx512<T>(r.last - r.first, n, k, in, k, walk.read + r.first, w + offset * k * n, n, out, n, walk.write + r.first, true);
  }
}

// y = conv(x) in row tasks.
template <typename T>
void forward_fused(const at::Tensor& x, const at::Tensor& w, const KernelMap& map, MapDirection direction, at::Tensor& y) {
  const Walk walk = walk_writing(map, direction == MapDirection::forward);
  const std::int64_t tasks = row_task_count(walk.write_rows);
  run_tasks(tasks, [&](std::int64_t, std::int64_t t) {
    accumulate_rows<T>(map, walk, walk.write_rows * t / tasks, walk.write_rows * (t + 1) / tasks, x.data_ptr<T>(), x.size(1), w.data_ptr<T>(), w.size(2),
                       y.data_ptr<T>());
  });
}

// Pairs per weight-gradient chunk: the chunk's x and grad_y rows stay in L2 while every tile of grad_w[k] streams them.
std::int64_t weight_chunk_for(std::int64_t requested, std::int64_t cin, std::int64_t cout, std::size_t element) {
  if (requested > 0) return requested;
  const auto rows = static_cast<std::int64_t>((std::size_t{256} << 10) / (static_cast<std::size_t>(cin + cout) * element));
  return std::clamp<std::int64_t>(rows, 64, 4096);
}

// Backward of forward_fused: feature-gradient tasks over x rows as in the forward (with w_k^T), weight-gradient
// tasks one per offset, chunks in pair order. Neither depends on the thread count.
template <typename T>
void backward_fused(const at::Tensor& x, const at::Tensor& w, const at::Tensor& grad_y, const KernelMap& map, MapDirection direction,
                    std::int64_t chunk_rows, at::Tensor* grad_x, at::Tensor* grad_w) {
  const Walk to_x = walk_writing(map, direction == MapDirection::transposed);  // reads grad_y rows, writes x rows
  const Walk forward = walk_writing(map, direction == MapDirection::forward);  // reads x rows, writes grad_y rows
  const std::int64_t cin = x.size(1), cout = w.size(2), id = map.identity_offset;
  const std::int64_t chunk = weight_chunk_for(chunk_rows, cin, cout, sizeof(T));
  const T* xp = x.data_ptr<T>();
  const T* gyp = grad_y.data_ptr<T>();
  T* gxp = grad_x ? grad_x->data_ptr<T>() : nullptr;
  T* gwp = grad_w ? grad_w->data_ptr<T>() : nullptr;
  at::Tensor w_t;
  if (grad_x) w_t = w.transpose(1, 2).contiguous();  // [K, cout, cin]
  const T* wtp = grad_x ? w_t.data_ptr<T>() : nullptr;
  const std::vector<std::int64_t> weight_offsets = grad_w ? offsets_by_size(map) : std::vector<std::int64_t>{};
  const auto weight_tasks = static_cast<std::int64_t>(weight_offsets.size());
  const std::int64_t row_tasks = grad_x ? row_task_count(to_x.write_rows) : 0;
  run_tasks(weight_tasks + row_tasks, [&](std::int64_t, std::int64_t t) {
    if (t < weight_tasks) {
      const std::int64_t k = weight_offsets[static_cast<std::size_t>(t)];
      const std::int64_t begin = map.offset_begin[static_cast<std::size_t>(k)], end = map.offset_begin[static_cast<std::size_t>(k + 1)];
      T* out = gwp + k * cin * cout;
      for (std::int64_t r0 = begin; r0 < end; r0 += chunk) {
        const std::int64_t m = std::min(chunk, end - r0);
        if (k == id)  // pairs (r, r) in row order: no gather needed
          kernels::gemm_tn_rows_avx512<T>(m, cout, cin, xp + (r0 - begin) * cin, cin, nullptr, gyp + (r0 - begin) * cout, cout, nullptr, out, cout);
        else
          kernels::gemm_tn_rows_avx512<T>(m, cout, cin, xp, cin, forward.read + r0, gyp, cout, forward.write + r0, out, cout);
      }
      return;
    }
    const std::int64_t task = t - weight_tasks;
    accumulate_rows<T>(map, to_x, to_x.write_rows * task / row_tasks, to_x.write_rows * (task + 1) / row_tasks, gyp, cout, wtp, cin, gxp);
  });
}

at::Tensor identity_or_zeros(const at::Tensor& x, const at::Tensor& w_or_undefined, std::int64_t rows, std::int64_t cols) {
  if (w_or_undefined.defined()) return at::mm(x, w_or_undefined);
  return at::zeros({rows, cols}, x.options());
}

// How a call computes: the device-agnostic tensor ops, or the CPU kernels with one of the two GEMMs.
enum class Path { tensor_ops, blas, fused };

at::Tensor forward_impl(const at::Tensor& x, const at::Tensor& w, const KernelMap& map, MapDirection direction, Path path, std::int64_t chunk_rows) {
  const bool forward = direction == MapDirection::forward;
  const std::int64_t write_rows = forward ? map.out_rows : map.in_rows;
  const std::int64_t cout = w.size(2);
  if (path == Path::fused) {
    at::Tensor y = at::empty({write_rows, cout}, x.options());
    if (write_rows > 0) AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "sparse_conv_forward", [&] { forward_fused<scalar_t>(x, w, map, direction, y); });
    return y;
  }
  at::Tensor y = identity_or_zeros(x, map.identity_offset >= 0 ? w.select(0, map.identity_offset) : at::Tensor(), write_rows, cout);
  if (path == Path::blas) {
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "sparse_conv_forward", [&] { propagate_blas<scalar_t>(x, w, map, direction, chunk_rows, y); });
    return y;
  }
  const at::Tensor& read = forward ? map.in_index : map.out_index;
  const at::Tensor& write = forward ? map.out_index : map.in_index;
  for (std::int64_t k = 0; k < map.kernel_volume; ++k) {
    const std::int64_t n = map.pairs_at(k), begin = map.offset_begin[static_cast<std::size_t>(k)];
    if (k == map.identity_offset || n == 0) continue;
    y.index_add_(0, write.slice(0, begin, begin + n), at::mm(x.index_select(0, read.slice(0, begin, begin + n)), w.select(0, k)));
  }
  return y;
}

void backward_impl(const at::Tensor& x, const at::Tensor& w, const at::Tensor& grad_y, const KernelMap& map, MapDirection direction, Path path,
                   std::int64_t chunk_rows, at::Tensor* grad_x, at::Tensor* grad_w) {
  const bool forward = direction == MapDirection::forward;
  const std::int64_t read_rows = forward ? map.in_rows : map.out_rows;
  const std::int64_t id = map.identity_offset;
  if (path == Path::fused) {
    if (grad_x) *grad_x = at::empty({read_rows, x.size(1)}, x.options());
    if (grad_w) *grad_w = at::zeros(w.sizes(), w.options());
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "sparse_conv_backward",
                               [&] { backward_fused<scalar_t>(x, w, grad_y, map, direction, chunk_rows, grad_x, grad_w); });
    return;
  }
  if (grad_x) *grad_x = identity_or_zeros(grad_y, id >= 0 ? w.select(0, id).t() : at::Tensor(), read_rows, x.size(1));
  if (grad_w) {
    *grad_w = at::zeros(w.sizes(), w.options());
    if (id >= 0) grad_w->select(0, id).copy_(at::mm(x.t(), grad_y));
  }
  if (path == Path::blas) {
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "sparse_conv_backward",
                               [&] { propagate_backward_blas<scalar_t>(x, w, grad_y, map, direction, chunk_rows, grad_x, grad_w); });
    return;
  }
  const at::Tensor& read = forward ? map.in_index : map.out_index;
  const at::Tensor& write = forward ? map.out_index : map.in_index;
  for (std::int64_t k = 0; k < map.kernel_volume; ++k) {
    const std::int64_t n = map.pairs_at(k), begin = map.offset_begin[static_cast<std::size_t>(k)];
    if (k == id || n == 0) continue;
    const at::Tensor r = read.slice(0, begin, begin + n), wr = write.slice(0, begin, begin + n);
    const at::Tensor gy = grad_y.index_select(0, wr);
    if (grad_x) grad_x->index_add_(0, r, at::mm(gy, w.select(0, k).t()));
    if (grad_w) grad_w->select(0, k).copy_(at::mm(x.index_select(0, r).t(), gy));
  }
}

struct KernelMapHolder : torch::CustomClassHolder {
  explicit KernelMapHolder(std::shared_ptr<const KernelMap> m) : map(std::move(m)) {}
  std::shared_ptr<const KernelMap> map;
};

class KernelMapConvolution : public torch::autograd::Function<KernelMapConvolution> {
 public:
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& x, const at::Tensor& w, const std::shared_ptr<const KernelMap>& map,
                            MapDirection direction, std::int64_t path, std::int64_t chunk_rows) {
    ctx->save_for_backward({x, w});
    ctx->saved_data["map"] = c10::IValue::make_capsule(c10::make_intrusive<KernelMapHolder>(map));
    ctx->saved_data["transposed"] = direction == MapDirection::transposed;
    ctx->saved_data["path"] = path;
    ctx->saved_data["chunk_rows"] = chunk_rows;
    return forward_impl(x, w, *map, direction, static_cast<Path>(path), chunk_rows);
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto holder = c10::static_intrusive_pointer_cast<KernelMapHolder>(ctx->saved_data["map"].toCapsule());
    const MapDirection direction = ctx->saved_data["transposed"].toBool() ? MapDirection::transposed : MapDirection::forward;
    const auto path = static_cast<Path>(ctx->saved_data["path"].toInt());
    const at::Tensor grad_y = grads[0].contiguous();
    at::Tensor grad_x, grad_w;
    backward_impl(saved[0], saved[1], grad_y, *holder->map, direction, path, ctx->saved_data["chunk_rows"].toInt(),
                  ctx->needs_input_grad(0) ? &grad_x : nullptr, ctx->needs_input_grad(1) ? &grad_w : nullptr);
    return {grad_x, grad_w, at::Tensor(), at::Tensor(), at::Tensor(), at::Tensor()};
  }
};

}  // namespace

CpuGemm resolve_cpu_gemm(CpuGemm requested) {
  switch (requested) {
    case CpuGemm::automatic: return kernels::avx512_available() ? CpuGemm::fused : CpuGemm::blas;
    case CpuGemm::fused:
      if (!kernels::avx512_available()) throw UsageError("the fused CPU convolution kernels need AVX-512F, which this CPU lacks (use cpu_gemm blas)");
      return CpuGemm::fused;
    case CpuGemm::blas: return CpuGemm::blas;
  }
  throw UsageError("unknown CPU GEMM " + std::to_string(static_cast<int>(requested)));
}

const char* to_string(CpuGemm gemm) {
  switch (gemm) {
    case CpuGemm::automatic: return "automatic";
    case CpuGemm::fused: return "fused";
    case CpuGemm::blas: return "blas";
  }
  return "unknown";
}

at::Tensor apply_kernel_map(const at::Tensor& features, const at::Tensor& weight, std::shared_ptr<const KernelMap> map, MapDirection direction,
                            const EngineOptions& options) {
  if (!map) throw Error("sparse convolution without a kernel map");
  const bool forward = direction == MapDirection::forward;
  const std::int64_t read_rows = forward ? map->in_rows : map->out_rows;
  if (!features.defined() || features.dim() != 2)
    throw Error("sparse convolution needs [rows, C_in] features, got " + (features.defined() ? c10::str(features.sizes()) : std::string("undefined")));
  if (features.size(0) != read_rows)
    throw Error("features have " + std::to_string(features.size(0)) + " rows, the kernel map reads " + std::to_string(read_rows));
  if (!weight.defined() || weight.dim() != 3 || weight.size(0) != map->kernel_volume || weight.size(1) != features.size(1))
    throw Error("weight must be [" + std::to_string(map->kernel_volume) + ", " + std::to_string(features.size(1)) + ", C_out], got " +
                (weight.defined() ? c10::str(weight.sizes()) : std::string("undefined")));
  if (weight.scalar_type() != features.scalar_type() || !at::isFloatingType(features.scalar_type()))
    throw Error("features (" + std::string(c10::toString(features.scalar_type())) + ") and weight (" + std::string(c10::toString(weight.scalar_type())) +
                ") must share one floating dtype");
  if (weight.device() != features.device() || map->in_index.device() != features.device())
    throw Error("features on " + features.device().str() + ", weight on " + weight.device().str() + ", kernel map on " + map->in_index.device().str());
  const bool cpu_kernels = uses_cpu_kernels(options, features.device());
  if (cpu_kernels && !features.device().is_cpu()) throw Error("the CPU convolution kernels got tensors on " + features.device().str());
  const Path path = !cpu_kernels ? Path::tensor_ops : resolve_cpu_gemm(options.cpu_gemm) == CpuGemm::fused ? Path::fused : Path::blas;
  return KernelMapConvolution::apply(features.contiguous(), weight.contiguous(), map, direction, static_cast<std::int64_t>(path), options.chunk_rows);
}

SparseTensor sparse_conv(const SparseTensor& input, const at::Tensor& weight, const SparseConvParams& params) {
  if (!input.defined()) throw Error("sparse_conv on an undefined sparse tensor");
  if (params.kernel_size < 1 || params.stride < 1 || params.dilation < 1)
    throw UsageError("sparse_conv needs kernel size, stride and dilation >= 1, got " + std::to_string(params.kernel_size) + ", " +
                     std::to_string(params.stride) + ", " + std::to_string(params.dilation));
  const auto& manager = input.manager();
  const int s = input.stride();
  KernelMapKey key{s, s * params.stride, params.kernel_size, params.dilation};
  int out_stride = key.out_stride;
  if (params.transposed) {
    if (s % params.stride != 0)
      throw UsageError("transposed convolution with stride " + std::to_string(params.stride) + " from tensor stride " + std::to_string(s) +
                       ": the tensor stride is not a multiple");
    out_stride = s / params.stride;
    if (!manager->has_stride(out_stride))
      throw UsageError("transposed convolution to tensor stride " + std::to_string(out_stride) + ": that coordinate set was never built in this batch");
    key = KernelMapKey{out_stride, s, params.kernel_size, params.dilation};
  }
  auto map = manager->kernel_map(key);
  at::Tensor y = apply_kernel_map(input.features(), weight, std::move(map), params.transposed ? MapDirection::transposed : MapDirection::forward,
                                  manager->options());
  return SparseTensor(manager, out_stride, std::move(y));
}

at::Tensor sparse_weight_from_conv3d(const at::Tensor& dense_weight) {
  if (dense_weight.dim() != 5) throw Error("conv3d weight must be 5-D, got " + c10::str(dense_weight.sizes()));
  const std::int64_t k = dense_weight.size(2);
  return dense_weight.permute({2, 3, 4, 1, 0}).reshape({k * k * k, dense_weight.size(1), dense_weight.size(0)}).contiguous();
}

at::Tensor sparse_weight_from_conv_transpose3d(const at::Tensor& dense_weight) {
  if (dense_weight.dim() != 5) throw Error("conv_transpose3d weight must be 5-D, got " + c10::str(dense_weight.sizes()));
  const std::int64_t k = dense_weight.size(2);
  return dense_weight.permute({2, 3, 4, 0, 1}).reshape({k * k * k, dense_weight.size(0), dense_weight.size(1)}).contiguous();
}

}  // namespace psa::trainer
