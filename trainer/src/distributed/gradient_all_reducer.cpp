#include "psa/trainer/distributed/gradient_all_reducer.hpp"

#include <ATen/ATen.h>
#include <c10/util/irange.h>

#include <mutex>
#include <string>

#include "psa/common/error.hpp"
#include "psa/trainer/distributed/process_group_collectives.hpp"

namespace psa::trainer {

namespace {

struct Bucket {
  std::vector<std::size_t> params;    // indices into Impl::params, in bucket order
  std::vector<std::int64_t> offsets;  // start of each parameter in `flat`
  at::Tensor flat;                    // every gradient of the bucket, back to back
  std::size_t remaining = 0;          // parameters whose gradient has not arrived this step
  bool ready = false;                 // every slot filled
  PendingCollective pending;          // the bucket's all-reduce, when launched asynchronously
};

}  // namespace

struct GradientAllReducer::Impl {
  std::vector<at::Tensor> params;
  const Collectives* collectives = nullptr;
  const ProcessGroupCollectives* group = nullptr;  // asynchronous launches when set
  GradientAllReducerParams settings;
  std::vector<Bucket> buckets;
  std::vector<std::size_t> bucket_of, slot_of;  // per parameter: its bucket and position in it
  std::vector<bool> arrived;                    // per parameter: gradient copied this step
  std::vector<unsigned> hook_ids;
  std::size_t next_launch = 0;
  bool armed = false;
  std::mutex mutex;  // autograd may run hooks on device threads

  bool active() const { return collectives != nullptr && collectives->world_size() > 1; }

  at::Tensor slot(std::size_t p) {
    Bucket& b = buckets[bucket_of[p]];
    const std::int64_t off = b.offsets[slot_of[p]];
    return b.flat.narrow(0, off, params[p].numel()).view(params[p].sizes());
  }

  // Launches ready buckets in index order only, so every rank issues the same sequence of collectives.
  void launch_ready() {
    while (next_launch < buckets.size() && buckets[next_launch].ready) {
      Bucket& b = buckets[next_launch];
      if (group != nullptr) b.pending = group->all_reduce_sum_async(b.flat);
      ++next_launch;
    }
  }

  void arrive(std::size_t p, const at::Tensor& grad) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!armed || arrived[p]) return;
    slot(p).copy_(grad);
    arrived[p] = true;
    Bucket& b = buckets[bucket_of[p]];
    if (--b.remaining == 0) {
      b.ready = true;
      launch_ready();
    }
  }

  void reset_step() {
    std::fill(arrived.begin(), arrived.end(), false);
    for (Bucket& b : buckets) {
      b.remaining = b.params.size();
      b.ready = false;
    }
    next_launch = 0;
  }
};

GradientAllReducer::GradientAllReducer(std::vector<at::Tensor> parameters, const Collectives& collectives, GradientAllReducerParams settings)
    : impl_(std::make_unique<Impl>()) {
  if (!(settings.bucket_megabytes > 0)) throw UsageError("gradient bucket size must be > 0 MB, got " + std::to_string(settings.bucket_megabytes));
  Impl& m = *impl_;
  m.collectives = &collectives;
  m.group = dynamic_cast<const ProcessGroupCollectives*>(&collectives);
  m.settings = settings;
  for (at::Tensor& p : parameters)
    if (p.defined() && p.requires_grad()) m.params.push_back(p);
  if (!m.active()) return;
  for (std::size_t i = 1; i < m.params.size(); ++i)
    if (m.params[i].scalar_type() != m.params[0].scalar_type() || m.params[i].device() != m.params[0].device())
      throw Error("GradientAllReducer needs parameters of one dtype and device; parameter " + std::to_string(i) + " is " +
                  std::string(c10::toString(m.params[i].scalar_type())) + " on " + m.params[i].device().str() + ", parameter 0 is " +
                  std::string(c10::toString(m.params[0].scalar_type())) + " on " + m.params[0].device().str());

  // Reverse registration order: the output layers' gradients arrive first.
  const double cap_bytes = settings.bucket_megabytes * 1024.0 * 1024.0;
  m.bucket_of.assign(m.params.size(), 0);
  m.slot_of.assign(m.params.size(), 0);
  std::vector<std::int64_t> bucket_numel;
  for (std::size_t k = m.params.size(); k-- > 0;) {
    const std::int64_t n = m.params[k].numel();
    const double bytes = static_cast<double>(n * m.params[k].element_size());
    if (m.buckets.empty() || (!m.buckets.back().params.empty() && static_cast<double>(bucket_numel.back() * m.params[k].element_size()) + bytes > cap_bytes)) {
      m.buckets.emplace_back();
      bucket_numel.push_back(0);
    }
    Bucket& b = m.buckets.back();
    m.bucket_of[k] = m.buckets.size() - 1;
    m.slot_of[k] = b.params.size();
    b.params.push_back(k);
    b.offsets.push_back(bucket_numel.back());
    bucket_numel.back() += n;
  }
  for (std::size_t i = 0; i < m.buckets.size(); ++i) m.buckets[i].flat = at::zeros({bucket_numel[i]}, m.params[0].options().requires_grad(false));
  m.arrived.assign(m.params.size(), false);
  m.reset_step();

  // Every rank must see the same layout, or the bucket all-reduces would pair unrelated gradients.
  std::vector<double> signature{static_cast<double>(m.params.size()), static_cast<double>(m.buckets.size())};
  for (const Bucket& b : m.buckets) signature.push_back(static_cast<double>(b.flat.numel()));
  const at::Tensor local = at::tensor(signature, at::TensorOptions().dtype(at::kDouble)).to(m.params[0].device());
  const at::Tensor summed = collectives.all_reduce_sum(local).cpu();
  const double w = collectives.world_size();
  for (std::size_t i = 0; i < signature.size(); ++i)
    if (summed[static_cast<std::int64_t>(i)].item<double>() != w * signature[i])
      throw Error("GradientAllReducer: ranks disagree on the parameters (rank " + std::to_string(collectives.rank()) + " has " +
                  std::to_string(m.params.size()) + " parameters in " + std::to_string(m.buckets.size()) +
                  " buckets); every rank must build the same model");

  if (settings.overlap_with_backward) {
    for (std::size_t p = 0; p < m.params.size(); ++p) {
      Impl* impl = &m;
      m.hook_ids.push_back(m.params[p].register_hook([impl, p](const at::Tensor& grad) { impl->arrive(p, grad); }));
    }
  }
}

GradientAllReducer::~GradientAllReducer() {
  if (!impl_) return;
  for (std::size_t p = 0; p < impl_->hook_ids.size(); ++p) impl_->params[p].remove_hook(impl_->hook_ids[p]);
  // A step abandoned by an exception may leave reductions in flight that write into our buckets.
  for (Bucket& b : impl_->buckets) try {
      b.pending.wait();
    } catch (...) {
    }
}

void GradientAllReducer::prepare_for_backward() {
  Impl& m = *impl_;
  if (!m.active()) return;
  std::lock_guard<std::mutex> lock(m.mutex);
  m.reset_step();
  m.armed = m.settings.overlap_with_backward;
}

void GradientAllReducer::synchronize() {
  Impl& m = *impl_;
  if (!m.active()) return;
  std::lock_guard<std::mutex> lock(m.mutex);
  m.armed = false;
  // Gradients the hooks did not see (overlap off, or parameters unused this step) are filled in here, in the
  // same bucket order on every rank.
  for (std::size_t bi = 0; bi < m.buckets.size(); ++bi) {
    Bucket& b = m.buckets[bi];
    if (b.ready) continue;
    for (std::size_t p : b.params) {
      if (m.arrived[p]) continue;
      const at::Tensor& g = m.params[p].grad();
      if (g.defined())
        m.slot(p).copy_(g);
      else
        m.slot(p).zero_();
      m.arrived[p] = true;
    }
    b.remaining = 0;
    b.ready = true;
  }
  m.launch_ready();
  const double scale = m.settings.reduction == GradientReduction::mean ? 1.0 / m.collectives->world_size() : 1.0;
  for (Bucket& b : m.buckets) {
    if (m.group != nullptr)
      b.pending.wait();
    else
      b.flat.copy_(m.collectives->all_reduce_sum(b.flat));
    if (scale != 1.0) b.flat.mul_(scale);
  }
  at::NoGradGuard no_grad;
  for (std::size_t p = 0; p < m.params.size(); ++p) {
    // A parameter frozen since the reducer was built (requires_grad off, the same on every rank) keeps no gradient:
    // an optimizer would treat the reduced zeros as one (AdamW's decoupled weight decay, momentum).
    if (!m.params[p].requires_grad()) continue;
    at::Tensor& g = m.params[p].mutable_grad();
    if (g.defined())
      g.copy_(m.slot(p));
    else
      g = m.slot(p).clone();
  }
  m.reset_step();
}

std::size_t GradientAllReducer::bucket_count() const { return impl_->buckets.size(); }

std::vector<std::vector<std::size_t>> GradientAllReducer::bucket_layout() const {
  std::vector<std::vector<std::size_t>> out;
  for (const Bucket& b : impl_->buckets) out.push_back(b.params);
  return out;
}

}  // namespace psa::trainer
