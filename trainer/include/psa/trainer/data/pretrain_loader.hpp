#pragma once
// Batches of the pretraining dataset in a seeded epoch order, sharded over data-parallel ranks and prefetched by
// worker threads. What a batch contains depends only on (seed, epoch, batch in epoch, rank, world size, batch
// size): never on the worker count or on timing, so runs repeat exactly and resume exactly.
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "psa/trainer/data/pretrain_batch.hpp"
#include "psa/trainer/data/pretrain_dataset.hpp"

namespace psa::trainer {

struct PretrainLoaderParams {
  std::int64_t batch_size = 8;     // scenes per batch on this rank (reference Waymo config: 16 per GPU on 2 GPUs)
  int rank = 0;                    // this process's data-parallel rank, 0 .. world_size-1
  int world_size = 1;              // data-parallel ranks; a global batch holds world_size * batch_size scenes
  bool drop_last = true;           // true: an epoch's trailing partial global batch is dropped; false: it is filled
                                   // up with the epoch's first scenes, so every rank always gets batch_size scenes
  int workers = 2;                 // prefetch threads; 0 = next() loads on the calling thread
  int prefetch_batches = 2;        // batches loaded ahead of the consumer, at least 1 (with workers > 0)
  std::int64_t start_epoch = 0;    // data position to start at: epoch ...
  std::int64_t start_batch = 0;    // ... and batch within it (resume: the batch after the last one trained)
  std::int64_t epochs = 0;         // next() returns nullopt once epoch `epochs` is reached; 0 = never ends
  bool keep_freed_memory = true;   // call keep_freed_memory_for_reuse() (process-wide malloc setting; loads run
                                   // up to 5x faster on VMs where page faults are slow)
};

// The dataset indices of one epoch, in order: a permutation of 0 .. size-1 seeded by (seed, epoch).
std::vector<std::int64_t> epoch_order(std::int64_t size, std::uint64_t seed, std::int64_t epoch);

class PretrainLoader {
 public:
  // Throws psa::UsageError for invalid parameters (rank outside [0, world_size), batch_size < 1, ...) or when the
  // dataset holds fewer scenes than one global batch with drop_last. The dataset must outlive the loader.
  PretrainLoader(const PretrainDataset& dataset, PretrainLoaderParams params);
  ~PretrainLoader();  // stops and joins the workers; never waits for batches nobody will take
  PretrainLoader(const PretrainLoader&) = delete;
  PretrainLoader& operator=(const PretrainLoader&) = delete;

  // The next batch in order (blocks until it is loaded), or nullopt after the last epoch. A load error in any
  // worker is rethrown here, as psa::Error naming the frame, when its batch is due; the loader then stays failed.
  std::optional<PretrainBatch> next();

  // Moves the data position: the next call to next() returns batch (epoch, batch_in_epoch). Prefetched batches
  // that are still ahead are kept (a batch's content depends only on its position). Throws psa::UsageError for a
  // negative position.
  void skip_to(std::int64_t epoch, std::int64_t batch_in_epoch);

  // Batches per epoch on every rank.
  std::int64_t iters_per_epoch() const { return iters_per_epoch_; }
  // Position of the batch the next call to next() returns.
  std::int64_t epoch() const;
  std::int64_t batch_in_epoch() const;
  const PretrainLoaderParams& params() const { return params_; }

  // Builds the batch at a position directly (what the workers run); deterministic and thread-safe.
  PretrainBatch load_batch(std::int64_t epoch, std::int64_t batch_in_epoch) const;
  // Dataset indices of this rank's scenes in that batch.
  std::vector<std::int64_t> batch_indices(std::int64_t epoch, std::int64_t batch_in_epoch) const;

 private:
  // One loaded position: its batch, or the exception its load threw.
  struct Slot {
    std::optional<PretrainBatch> batch;  // set on success
    std::exception_ptr error;            // set on failure, rethrown by next()
  };
  void worker_loop();
  bool finished(std::int64_t linear) const;

  const PretrainDataset& dataset_;
  PretrainLoaderParams params_;
  std::int64_t iters_per_epoch_ = 0;
  std::int64_t next_linear_ = 0;  // consumer position: epoch * iters_per_epoch + batch_in_epoch

  // Shared with the workers, guarded by mutex_.
  mutable std::mutex mutex_;
  std::condition_variable ready_;       // a slot was filled
  std::condition_variable space_;       // the consumer advanced or the loader stops
  std::int64_t claimed_linear_ = 0;     // next position a worker will load
  std::map<std::int64_t, Slot> slots_;  // loaded or failed positions not yet taken
  bool stopping_ = false;
  bool failed_ = false;
  std::vector<std::thread> threads_;
  // Cached epoch orders (an epoch's permutation is reused by all of its batches).
  mutable std::mutex order_mutex_;
  mutable std::map<std::int64_t, std::shared_ptr<const std::vector<std::int64_t>>> orders_;
};

}  // namespace psa::trainer
