#include "psa/trainer/data/pretrain_loader.hpp"

#include <algorithm>
#include <exception>
#include <numeric>
#include <string>

#include "psa/augment/random.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/data/pretrain_collate.hpp"

namespace psa::trainer {
namespace {

// Keeps the epoch order's stream apart from the view draws, which mix the same base seed.
constexpr std::uint64_t kEpochOrderStream = 0x6570'6f63'685f'6f72ULL;

void check_params(const PretrainLoaderParams& p) {
  const auto fail = [](const std::string& what) { throw UsageError("pretraining loader: " + what); };
  if (p.batch_size < 1) fail("batch_size must be >= 1, got " + std::to_string(p.batch_size));
  if (p.world_size < 1) fail("world_size must be >= 1, got " + std::to_string(p.world_size));
  if (p.rank < 0 || p.rank >= p.world_size)
    fail("rank " + std::to_string(p.rank) + " outside [0, " + std::to_string(p.world_size) + ")");
  if (p.workers < 0) fail("workers must be >= 0, got " + std::to_string(p.workers));
  if (p.prefetch_batches < 1) fail("prefetch_batches must be >= 1, got " + std::to_string(p.prefetch_batches));
  if (p.start_epoch < 0 || p.start_batch < 0)
    fail("start position (epoch " + std::to_string(p.start_epoch) + ", batch " + std::to_string(p.start_batch) +
         ") must not be negative");
  if (p.epochs < 0) fail("epochs must be >= 0, got " + std::to_string(p.epochs));
}

}  // namespace

std::vector<std::int64_t> epoch_order(std::int64_t size, std::uint64_t seed, std::int64_t epoch) {
  std::vector<std::int64_t> order(static_cast<std::size_t>(std::max<std::int64_t>(size, 0)));
  std::iota(order.begin(), order.end(), std::int64_t{0});
  augment::Rng rng(augment::mix_seed(augment::mix_seed(seed, kEpochOrderStream), static_cast<std::uint64_t>(epoch)));
  // Fisher-Yates with our portable Rng: the same order on every standard library.
  for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
  return order;
}

PretrainLoader::PretrainLoader(const PretrainDataset& dataset, PretrainLoaderParams params)
    : dataset_(dataset), params_(params) {
  check_params(params_);
  if (params_.keep_freed_memory) keep_freed_memory_for_reuse();
  const std::int64_t global = params_.batch_size * params_.world_size;
  const std::int64_t n = dataset_.size();
  iters_per_epoch_ = params_.drop_last ? n / global : (n + global - 1) / global;
  if (iters_per_epoch_ == 0)
    throw UsageError("pretraining loader: the dataset has " + std::to_string(n) +
                     " frames, fewer than one global batch of " + std::to_string(global) + " (world_size " +
                     std::to_string(params_.world_size) + " x batch_size " + std::to_string(params_.batch_size) +
                     ") with drop_last; use a smaller batch or drop_last false");
  // A start batch past the end of its epoch means the next epoch (resume after an epoch's last batch).
  next_linear_ = params_.start_epoch * iters_per_epoch_ + params_.start_batch;
  claimed_linear_ = next_linear_;
  threads_.reserve(static_cast<std::size_t>(params_.workers));
  for (int w = 0; w < params_.workers; ++w) threads_.emplace_back([this] { worker_loop(); });
}

PretrainLoader::~PretrainLoader() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  space_.notify_all();
  ready_.notify_all();
  for (auto& t : threads_) t.join();
}

bool PretrainLoader::finished(std::int64_t linear) const {
  return params_.epochs > 0 && linear >= params_.epochs * iters_per_epoch_;
}

std::int64_t PretrainLoader::epoch() const { return next_linear_ / iters_per_epoch_; }
std::int64_t PretrainLoader::batch_in_epoch() const { return next_linear_ % iters_per_epoch_; }

std::vector<std::int64_t> PretrainLoader::batch_indices(std::int64_t epoch, std::int64_t batch_in_epoch) const {
  if (epoch < 0 || batch_in_epoch < 0 || batch_in_epoch >= iters_per_epoch_)
    throw UsageError("batch position (epoch " + std::to_string(epoch) + ", batch " + std::to_string(batch_in_epoch) +
                     ") outside [0, " + std::to_string(iters_per_epoch_) + ") batches per epoch");
  std::shared_ptr<const std::vector<std::int64_t>> order;
  {
    std::lock_guard lock(order_mutex_);
    auto& cached = orders_[epoch];
    if (!cached) cached = std::make_shared<const std::vector<std::int64_t>>(epoch_order(dataset_.size(), dataset_.params().seed, epoch));
    order = cached;
    // Workers straddle at most an epoch boundary; older orders are not needed again.
    while (orders_.size() > 3) orders_.erase(orders_.begin());
  }
  const auto n = static_cast<std::int64_t>(order->size());
  const std::int64_t first = batch_in_epoch * params_.batch_size * params_.world_size + params_.rank * params_.batch_size;
  std::vector<std::int64_t> indices;
  indices.reserve(static_cast<std::size_t>(params_.batch_size));
  // Positions past the end only occur without drop_last: they wrap to the epoch's first scenes.
  for (std::int64_t k = 0; k < params_.batch_size; ++k) indices.push_back((*order)[static_cast<std::size_t>((first + k) % n)]);
  return indices;
}

PretrainBatch PretrainLoader::load_batch(std::int64_t epoch, std::int64_t batch_in_epoch) const {
  const auto indices = batch_indices(epoch, batch_in_epoch);
  std::vector<PretrainSample> samples;
  samples.reserve(indices.size());
  for (const auto index : indices) {
    try {
      samples.push_back(dataset_.load(index, dataset_.draw_seed(epoch, index)));
    } catch (const Error&) {
      throw;  // already names its frame
    } catch (const std::exception& e) {
      // e.g. std::bad_alloc: still say which frame was being loaded.
      const auto& ref = dataset_.frame(index);
      throw Error(std::string("loading failed: ") + e.what(), {ref.points.string(), ref.id});
    }
  }
  PretrainBatch batch = collate(std::move(samples));
  batch.epoch = epoch;
  batch.batch_in_epoch = batch_in_epoch;
  return batch;
}

void PretrainLoader::worker_loop() {
  for (;;) {
    std::int64_t position = 0;
    {
      std::unique_lock lock(mutex_);
      space_.wait(lock, [&] {
        return stopping_ || finished(claimed_linear_) || claimed_linear_ < next_linear_ + params_.prefetch_batches;
      });
      if (stopping_ || finished(claimed_linear_)) return;
      position = claimed_linear_++;
    }
    Slot slot;
    try {
      slot.batch = load_batch(position / iters_per_epoch_, position % iters_per_epoch_);
    } catch (...) {
      slot.error = std::current_exception();
    }
    {
      std::lock_guard lock(mutex_);
      // After a skip_to backwards or forwards, a batch nobody will ask for is dropped here.
      if (position >= next_linear_ && position < next_linear_ + params_.prefetch_batches)
        slots_[position] = std::move(slot);
    }
    ready_.notify_all();
  }
}

void PretrainLoader::skip_to(std::int64_t epoch, std::int64_t batch_in_epoch) {
  if (epoch < 0 || batch_in_epoch < 0)
    throw UsageError("pretraining loader: skip_to(" + std::to_string(epoch) + ", " + std::to_string(batch_in_epoch) +
                     ") must not be negative");
  {
    std::lock_guard lock(mutex_);
    next_linear_ = epoch * iters_per_epoch_ + batch_in_epoch;
    std::erase_if(slots_, [&](const auto& entry) {
      return entry.first < next_linear_ || entry.first >= next_linear_ + params_.prefetch_batches;
    });
    // Positions between the new start and the old claim front that were never loaded must be claimed again.
    claimed_linear_ = next_linear_;
    while (slots_.count(claimed_linear_)) ++claimed_linear_;
  }
  space_.notify_all();
}

std::optional<PretrainBatch> PretrainLoader::next() {
  if (failed_) throw Error("pretraining loader: stopped by an earlier load error");
  if (finished(next_linear_)) return std::nullopt;
  if (threads_.empty()) {
    try {
      auto batch = load_batch(next_linear_ / iters_per_epoch_, next_linear_ % iters_per_epoch_);
      ++next_linear_;
      return batch;
    } catch (...) {
      failed_ = true;
      throw;
    }
  }
  Slot slot;
  {
    std::unique_lock lock(mutex_);
    ready_.wait(lock, [&] { return slots_.count(next_linear_) != 0; });
    auto node = slots_.extract(next_linear_);
    slot = std::move(node.mapped());
    ++next_linear_;
    if (slot.error) {
      failed_ = true;
      stopping_ = true;  // batches after a failure would never be taken
    }
  }
  space_.notify_all();
  if (slot.error) std::rethrow_exception(slot.error);
  return std::move(slot.batch);
}

}  // namespace psa::trainer
