#include "psa/trainer/distributed/process_group_collectives.hpp"

#include <torch/csrc/autograd/custom_function.h>
#include <torch/csrc/distributed/c10d/FileStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#if defined(PSA_HAVE_NCCL)
#ifndef USE_C10D_NCCL
#define USE_C10D_NCCL
#endif
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <chrono>
#include <string>

#include "psa/common/error.hpp"
#include "psa/common/log.hpp"

namespace psa::trainer {

struct PendingCollective::State {
  c10::intrusive_ptr<c10d::Work> work;
  std::chrono::milliseconds timeout{0};
};

PendingCollective::PendingCollective() = default;
PendingCollective::PendingCollective(std::unique_ptr<State> state) : state_(std::move(state)) {}
PendingCollective::~PendingCollective() = default;
PendingCollective::PendingCollective(PendingCollective&&) noexcept = default;
PendingCollective& PendingCollective::operator=(PendingCollective&&) noexcept = default;
bool PendingCollective::valid() const { return state_ != nullptr && state_->work; }

namespace {

// c10d reports failures (a peer gone, a timeout) as c10::Error; the tools expect psa::Error.
template <typename Fn>
auto translating(const char* what, Fn&& fn) {
  try {
    return fn();
  } catch (const c10::Error& e) {
    throw Error(std::string("distributed ") + what + " failed: " + e.what_without_backtrace());
  }
}

bool is_loopback(const std::string& host) { return host == "127.0.0.1" || host == "localhost" || host == "::1"; }

}  // namespace

void PendingCollective::wait() {
  if (!valid()) return;
  translating("collective", [&] { return state_->work->wait(state_->timeout); });
  state_.reset();
}

struct ProcessGroupCollectives::Impl {
  DistributedOptions options;
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroup> group;
  std::chrono::milliseconds timeout{0};

  void wait(const c10::intrusive_ptr<c10d::Work>& work, const char* what) const {
    translating(what, [&] { return work->wait(timeout); });
  }
};

namespace {

// forward: the sum over ranks; backward: the incoming gradients summed over ranks (every rank's loss depends
// on every rank's input through the sum).
struct AllReduceSumFunction : public torch::autograd::Function<AllReduceSumFunction> {
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& input, const ProcessGroupCollectives* self) {
    ctx->saved_data["collectives"] = static_cast<std::int64_t>(reinterpret_cast<std::intptr_t>(self));
    return self->all_reduce_sum(input);
  }
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::tensor_list grads) {
    const auto* self = reinterpret_cast<const ProcessGroupCollectives*>(static_cast<std::intptr_t>(ctx->saved_data["collectives"].toInt()));
    return {self->all_reduce_sum(grads[0].contiguous()), at::Tensor()};
  }
};

}  // namespace

bool nccl_available() {
#if defined(PSA_HAVE_NCCL)
  return true;
#else
  return false;
#endif
}

ProcessGroupCollectives::ProcessGroupCollectives(const DistributedOptions& o) : impl_(std::make_unique<Impl>()) {
  if (o.world_size < 1 || o.rank < 0 || o.rank >= o.world_size)
    throw UsageError("distributed options are not resolved: rank " + std::to_string(o.rank) + " of world size " + std::to_string(o.world_size));
  impl_->options = o;
  impl_->timeout = std::chrono::milliseconds(static_cast<std::int64_t>(o.timeout_s * 1000));
  translating("rendezvous", [&] {
    if (!o.rendezvous_file.empty()) {
      impl_->store = c10::make_intrusive<c10d::FileStore>(o.rendezvous_file, o.world_size);
    } else {
      c10d::TCPStoreOptions t;
      t.port = static_cast<std::uint16_t>(o.master_port);
      t.isServer = o.rank == 0;
      t.numWorkers = static_cast<std::size_t>(o.world_size);
      t.waitWorkers = true;
      t.timeout = impl_->timeout;
      impl_->store = c10::make_intrusive<c10d::TCPStore>(o.master_addr, t);
    }
    impl_->store->setTimeout(impl_->timeout);
    if (o.backend == DistributedBackend::nccl) {
#if defined(PSA_HAVE_NCCL)
      auto nccl = c10d::ProcessGroupNCCL::Options::create();
      nccl->timeout = impl_->timeout;
      impl_->group = c10::make_intrusive<c10d::ProcessGroupNCCL>(impl_->store, o.rank, o.world_size, nccl);
#else
      throw UsageError("--backend nccl: this build's libtorch has no CUDA/NCCL; use --backend gloo or build against a CUDA libtorch (docs/gpu.md)");
#endif
    } else {
      auto gloo = c10d::ProcessGroupGloo::Options::create(impl_->timeout);
      if (!o.gloo_interface.empty())
        gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(o.gloo_interface));
      else if (is_loopback(o.master_addr))
        gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
      else
        gloo->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
      impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, o.rank, o.world_size, gloo);
    }
    return 0;
  });
  log::debug("distributed: " + o.describe());
}

ProcessGroupCollectives::~ProcessGroupCollectives() = default;

int ProcessGroupCollectives::world_size() const { return impl_->options.world_size; }
int ProcessGroupCollectives::rank() const { return impl_->options.rank; }
const DistributedOptions& ProcessGroupCollectives::options() const { return impl_->options; }

at::Tensor ProcessGroupCollectives::all_reduce_sum(const at::Tensor& t) const {
  std::vector<at::Tensor> buffer{t.detach().contiguous().clone()};
  impl_->wait(impl_->group->allreduce(buffer), "all-reduce");
  return buffer[0];
}

PendingCollective ProcessGroupCollectives::all_reduce_sum_async(at::Tensor& t) const {
  if (!t.is_contiguous()) throw Error("all_reduce_sum_async needs a contiguous tensor");
  std::vector<at::Tensor> buffer{t};
  auto state = std::make_unique<PendingCollective::State>();
  state->work = translating("all-reduce", [&] { return impl_->group->allreduce(buffer); });
  state->timeout = impl_->timeout;
  return PendingCollective(std::move(state));
}

at::Tensor ProcessGroupCollectives::all_reduce_sum_differentiable(const at::Tensor& t) const {
  return AllReduceSumFunction::apply(t, this);
}

void ProcessGroupCollectives::broadcast(at::Tensor& t, int root) const {
  if (root < 0 || root >= world_size()) throw Error("broadcast root " + std::to_string(root) + " outside world size " + std::to_string(world_size()));
  std::vector<at::Tensor> buffer{t};
  c10d::BroadcastOptions bo;
  bo.rootRank = root;
  impl_->wait(impl_->group->broadcast(buffer, bo), "broadcast");
}

void ProcessGroupCollectives::barrier() const { impl_->wait(impl_->group->barrier(), "barrier"); }

at::Tensor ProcessGroupCollectives::all_gather_rows(const at::Tensor& t) const {
  if (t.dim() < 1) throw Error("all_gather_rows needs a tensor with a row dimension, got a scalar");
  const int w = world_size();
  const at::Tensor local = t.detach().contiguous();
  const std::int64_t trailing = local.size(0) > 0 ? local.numel() / local.size(0) : [&] {
    std::int64_t n = 1;
    for (std::int64_t d = 1; d < local.dim(); ++d) n *= local.size(d);
    return n;
  }();
  // Shapes first: row counts to pad and unpad, and the trailing shape to catch mismatched callers with numbers
  // instead of a Gloo size error.
  const at::Tensor shape = at::tensor(std::vector<std::int64_t>{local.size(0), local.dim(), trailing}, at::TensorOptions().dtype(at::kLong)).to(local.device());
  std::vector<std::vector<at::Tensor>> shape_out(1);
  for (int r = 0; r < w; ++r) shape_out[0].push_back(at::empty_like(shape));
  std::vector<at::Tensor> shape_in{shape};
  impl_->wait(impl_->group->allgather(shape_out, shape_in), "all-gather (row counts)");
  std::vector<std::int64_t> rows(static_cast<std::size_t>(w));
  std::int64_t most = 0;
  for (int r = 0; r < w; ++r) {
    const at::Tensor s = shape_out[0][static_cast<std::size_t>(r)].cpu();
    const std::int64_t* v = s.data_ptr<std::int64_t>();
    if (v[1] != local.dim() || v[2] != trailing)
      throw Error("all_gather_rows: rank " + std::to_string(r) + " has " + std::to_string(v[1]) + " dimensions and " + std::to_string(v[2]) +
                  " values per row, rank " + std::to_string(rank()) + " has " + std::to_string(local.dim()) + " and " + std::to_string(trailing));
    rows[static_cast<std::size_t>(r)] = v[0];
    most = std::max(most, v[0]);
  }
  std::vector<std::int64_t> padded_shape(local.sizes().begin(), local.sizes().end());
  padded_shape[0] = most;
  std::vector<std::int64_t> result_shape = padded_shape;
  std::int64_t total = 0;
  for (std::int64_t r : rows) total += r;
  result_shape[0] = total;
  if (most == 0) return at::empty(result_shape, local.options());
  at::Tensor padded = at::zeros(padded_shape, local.options());
  if (local.size(0) > 0) padded.narrow(0, 0, local.size(0)).copy_(local);
  std::vector<std::vector<at::Tensor>> out(1);
  for (int r = 0; r < w; ++r) out[0].push_back(at::empty(padded_shape, local.options()));
  std::vector<at::Tensor> in{padded};
  impl_->wait(impl_->group->allgather(out, in), "all-gather");
  std::vector<at::Tensor> parts;
  for (int r = 0; r < w; ++r) parts.push_back(out[0][static_cast<std::size_t>(r)].narrow(0, 0, rows[static_cast<std::size_t>(r)]));
  return at::cat(parts, 0);
}

std::unique_ptr<Collectives> make_collectives(const DistributedOptions& resolved) {
  if (resolved.backend == DistributedBackend::nccl && !nccl_available())
    throw UsageError("--backend nccl: this build's libtorch has no CUDA/NCCL; use --backend gloo or build against a CUDA libtorch (docs/gpu.md)");
  if (resolved.world_size <= 1) return std::make_unique<Collectives>();
  return std::make_unique<ProcessGroupCollectives>(resolved);
}

}  // namespace psa::trainer
