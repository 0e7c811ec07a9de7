#include "psa/trainer/row_linear.hpp"

#include <ATen/Dispatch.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/linear.h>
#include <ATen/ops/sum.h>
#include <ATen/ops/zeros.h>
#include <torch/csrc/autograd/custom_function.h>

#include <algorithm>
#include <string>

#include "cpu_tasks.hpp"
#include "kernels/row_gemm.hpp"
#include "psa/common/error.hpp"

namespace psa::trainer {

namespace {

using cpu_tasks::row_task_count;
using cpu_tasks::run_tasks;

// Row blocks of the weight gradient: a fixed count, so the summation order never depends on the threads.
constexpr std::int64_t kWeightBlocks = 8;

template <typename T>
void forward_rows(const at::Tensor& x, const at::Tensor& weight_t, const at::Tensor& bias, at::Tensor& y) {
  const std::int64_t rows = x.size(0), in = x.size(1), out = weight_t.size(1);
  const T* xp = x.data_ptr<T>();
  const T* wp = weight_t.data_ptr<T>();
  const T* bp = bias.defined() ? bias.data_ptr<T>() : nullptr;
  T* yp = y.data_ptr<T>();
  const std::int64_t tasks = row_task_count(rows);
  run_tasks(tasks, [&](std::int64_t, std::int64_t t) {
    const std::int64_t r0 = rows * t / tasks, r1 = rows * (t + 1) / tasks;
    kernels::gemm_rows_avx512<T>(r1 - r0, out, in, xp + r0 * in, in, nullptr, wp, out, yp + r0 * out, out, nullptr, false);
    if (bp)
      for (std::int64_t r = r0; r < r1; ++r)
        for (std::int64_t j = 0; j < out; ++j) yp[r * out + j] += bp[j];
  });
}

// grad_x = grad_y W (row tasks) and grad_W = grad_y^T x (kWeightBlocks row blocks, then summed in block order).
template <typename T>
void backward_rows(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& grad_y, at::Tensor* grad_x, at::Tensor* grad_w) {
  const std::int64_t rows = x.size(0), in = x.size(1), out = weight.size(0);
  const T* xp = x.data_ptr<T>();
  const T* wp = weight.data_ptr<T>();
  const T* gyp = grad_y.data_ptr<T>();
  T* gxp = grad_x ? grad_x->data_ptr<T>() : nullptr;
  at::Tensor partial = grad_w ? at::zeros({kWeightBlocks, out, in}, x.options()) : at::Tensor();
  T* pp = grad_w ? partial.data_ptr<T>() : nullptr;
  // Rows per call of the weight kernel: its grad_y and x rows stay in L2 while every tile streams them.
  const std::int64_t chunk = std::clamp<std::int64_t>((std::int64_t{256} << 10) / ((in + out) * static_cast<std::int64_t>(sizeof(T))), 64, 4096);
  const std::int64_t weight_tasks = grad_w ? kWeightBlocks : 0, row_tasks = grad_x ? row_task_count(rows) : 0;
  run_tasks(weight_tasks + row_tasks, [&](std::int64_t, std::int64_t t) {
    if (t < weight_tasks) {
      const std::int64_t b0 = rows * t / kWeightBlocks, b1 = rows * (t + 1) / kWeightBlocks;
      for (std::int64_t r0 = b0; r0 < b1; r0 += chunk)
        kernels::gemm_tn_rows_avx512<T>(std::min(chunk, b1 - r0), in, out, gyp + r0 * out, out, nullptr, xp + r0 * in, in, nullptr,
                                        pp + t * out * in, in);
      return;
    }
    const std::int64_t task = t - weight_tasks;
    const std::int64_t r0 = rows * task / row_tasks, r1 = rows * (task + 1) / row_tasks;
    kernels::gemm_rows_avx512<T>(r1 - r0, in, out, gyp + r0 * out, out, nullptr, wp, in, gxp + r0 * in, in, nullptr, false);
  });
  if (grad_w) *grad_w = partial.sum(0);
}

class RowLinearFunction : public torch::autograd::Function<RowLinearFunction> {
 public:
  // `bias` is an empty tensor for none: custom Functions take no undefined tensor arguments.
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias_or_empty,
                            bool has_bias) {
    const at::Tensor bias = has_bias ? bias_or_empty : at::Tensor();
    ctx->save_for_backward({x, weight});
    ctx->saved_data["has_bias"] = has_bias;
    at::Tensor y = at::empty({x.size(0), weight.size(0)}, x.options());
    if (x.size(0) == 0) return y;
    const at::Tensor weight_t = weight.t().contiguous();  // [in, out]
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "row_linear", [&] { forward_rows<scalar_t>(x, weight_t, bias, y); });
    return y;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const at::Tensor& x = saved[0];
    const at::Tensor& weight = saved[1];
    const at::Tensor grad_y = grads[0].contiguous();
    at::Tensor grad_x, grad_w, grad_b;
    if (ctx->needs_input_grad(0)) grad_x = at::empty(x.sizes(), x.options());
    if (x.size(0) == 0) {
      if (ctx->needs_input_grad(1)) grad_w = at::zeros(weight.sizes(), weight.options());
    } else {
      AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "row_linear_backward", [&] {
        backward_rows<scalar_t>(x, weight, grad_y, grad_x.defined() ? &grad_x : nullptr, ctx->needs_input_grad(1) ? &grad_w : nullptr);
      });
    }
    if (ctx->saved_data["has_bias"].toBool() && ctx->needs_input_grad(2)) grad_b = grad_y.sum(0);
    return {grad_x, grad_w, grad_b, at::Tensor()};
  }
};

}  // namespace

at::Tensor row_linear(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias) {
  if (!x.defined() || x.dim() != 2 || !weight.defined() || weight.dim() != 2 || x.size(1) != weight.size(1))
    throw Error("row_linear needs x [rows, in] and weight [out, in], got " + (x.defined() ? c10::str(x.sizes()) : std::string("undefined")) + " and " +
                (weight.defined() ? c10::str(weight.sizes()) : std::string("undefined")));
  if (bias.defined() && (bias.dim() != 1 || bias.size(0) != weight.size(0)))
    throw Error("row_linear bias must have " + std::to_string(weight.size(0)) + " entries, got " + c10::str(bias.sizes()));
  const bool fused = x.device().is_cpu() && kernels::avx512_available() && (x.scalar_type() == at::kFloat || x.scalar_type() == at::kDouble) &&
                     weight.scalar_type() == x.scalar_type() && (!bias.defined() || bias.scalar_type() == x.scalar_type());
  if (!fused) return at::linear(x, weight, bias);
  return RowLinearFunction::apply(x.contiguous(), weight.contiguous(), bias.defined() ? bias.contiguous() : at::empty({0}, x.options()), bias.defined());
}

}  // namespace psa::trainer
