#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <set>

#include "pretrain_test_data.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/data/pretrain_loader.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;

namespace psa::trainer {
namespace {

using test_data::TinyCluster;

// Seven small frames with two clusters each; views from the reference pipeline (no beam augmentation, which would
// only slow the tests down).
class PretrainLoaderTest : public ::testing::Test {
 protected:
  static test_data::TinyDataset write_frames(const fs::path& root) {
    std::vector<test_data::TinyFrame> frames;
    for (int f = 0; f < 7; ++f)
      frames.push_back({std::string(1, 'f').append(std::to_string(f)), {TinyCluster{8, static_cast<float>(f), 150}, TinyCluster{-6, 4, 150}}, 800});
    return test_data::write_tiny_dataset(root, frames);
  }
  // Written once for the read-only tests (each file write fsyncs, which is slow on a busy disk).
  static const test_data::TinyDataset& shared_dataset() {
    static test::TempDir dir;
    static const test_data::TinyDataset ds = write_frames(dir.path());
    return ds;
  }
  void SetUp() override {
    ds_ = shared_dataset();
    params_ = test_data::plain_params({});
    params_.pipeline_yaml.clear();
    params_.max_voxels = 500;
    params_.seed = 42;
  }
  // A private copy for tests that damage files.
  void use_private_dataset() { ds_ = write_frames(tmp_.path()); }
  std::vector<std::string> run(const PretrainDataset& dataset, PretrainLoaderParams lp, int batches) {
    PretrainLoader loader(dataset, lp);
    std::vector<std::string> out;
    for (int b = 0; b < batches; ++b) {
      auto batch = loader.next();
      if (!batch) break;
      out.push_back(test_data::serialize(*batch));
    }
    return out;
  }
  test::TempDir tmp_;
  test_data::TinyDataset ds_;
  PretrainDataParams params_;
};

TEST(EpochOrder, IsASeededPermutationPerEpoch) {
  const auto a = epoch_order(50, 3, 0), b = epoch_order(50, 3, 0), c = epoch_order(50, 3, 1), d = epoch_order(50, 4, 0);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_NE(a, d);
  auto sorted = a;
  std::sort(sorted.begin(), sorted.end());
  for (std::int64_t i = 0; i < 50; ++i) EXPECT_EQ(sorted[static_cast<std::size_t>(i)], i);
  EXPECT_TRUE(epoch_order(0, 1, 0).empty());
  EXPECT_EQ(epoch_order(1, 1, 5), (std::vector<std::int64_t>{0}));
}

TEST_F(PretrainLoaderTest, ItersPerEpochAndBadParameters) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.workers = 0;
  lp.batch_size = 2;
  EXPECT_EQ(PretrainLoader(dataset, lp).iters_per_epoch(), 3);  // 7 frames, drop_last
  lp.drop_last = false;
  EXPECT_EQ(PretrainLoader(dataset, lp).iters_per_epoch(), 4);
  lp.world_size = 2;
  EXPECT_EQ(PretrainLoader(dataset, lp).iters_per_epoch(), 2);
  lp.drop_last = true;
  EXPECT_EQ(PretrainLoader(dataset, lp).iters_per_epoch(), 1);
  lp.batch_size = 4;  // 8 scenes per global batch > 7 frames
  EXPECT_THROW(PretrainLoader(dataset, lp), UsageError);
  const auto bad = [&](auto edit) {
    PretrainLoaderParams p;
    p.workers = 0;
    edit(p);
    EXPECT_THROW(PretrainLoader(dataset, p), UsageError);
  };
  bad([](PretrainLoaderParams& p) { p.batch_size = 0; });
  bad([](PretrainLoaderParams& p) { p.world_size = 0; });
  bad([](PretrainLoaderParams& p) { p.rank = 1; });
  bad([](PretrainLoaderParams& p) { p.rank = -1; });
  bad([](PretrainLoaderParams& p) { p.workers = -2; });
  bad([](PretrainLoaderParams& p) { p.prefetch_batches = 0; });
  bad([](PretrainLoaderParams& p) { p.start_batch = -1; });
}

TEST_F(PretrainLoaderTest, EpochCoversEveryFrameOnceAndDropLastFillsFromTheStart) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.workers = 0;
  lp.batch_size = 3;
  PretrainLoader loader(dataset, lp);
  std::set<std::int64_t> seen;
  for (std::int64_t b = 0; b < loader.iters_per_epoch(); ++b)
    for (const auto i : loader.batch_indices(0, b)) EXPECT_TRUE(seen.insert(i).second) << "index " << i << " twice";
  EXPECT_EQ(seen.size(), 6u);  // 7 frames, 2 batches of 3, the 7th dropped
  lp.drop_last = false;
  PretrainLoader filling(dataset, lp);
  const auto order = epoch_order(7, params_.seed, 0);
  EXPECT_EQ(filling.batch_indices(0, 2), (std::vector<std::int64_t>{order[6], order[0], order[1]}));
  EXPECT_THROW(filling.batch_indices(0, 3), UsageError);
}

TEST_F(PretrainLoaderTest, BatchesAreIdenticalForAnyWorkerCount) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.batch_size = 2;
  lp.workers = 0;
  const auto serial = run(dataset, lp, 5);  // crosses into epoch 1 (3 batches per epoch)
  ASSERT_EQ(serial.size(), 5u);
  EXPECT_NE(serial[0], serial[1]);
  for (int workers : {1, 3}) {
    lp.workers = workers;
    lp.prefetch_batches = workers == 3 ? 4 : 1;
    EXPECT_EQ(run(dataset, lp, 5), serial) << workers << " workers";
  }
}

TEST_F(PretrainLoaderTest, TwoRanksOfBEqualOneRankOf2B) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams one;
  one.batch_size = 2;
  one.workers = 0;
  PretrainLoaderParams r0 = one, r1 = one;
  one.batch_size = 4;
  r0.world_size = r1.world_size = 2;
  r1.rank = 1;
  PretrainLoader whole(dataset, one), rank0(dataset, r0), rank1(dataset, r1);
  ASSERT_EQ(whole.iters_per_epoch(), rank0.iters_per_epoch());
  for (int b = 0; b < 3; ++b) {  // into epoch 1 (1 global batch per epoch)
    const auto w = whole.next(), a = rank0.next(), c = rank1.next();
    ASSERT_TRUE(w && a && c);
    ASSERT_EQ(w->scenes(), 4);
    ASSERT_EQ(a->scenes(), 2);
    for (int s = 0; s < 2; ++s) {
      EXPECT_EQ(test_data::serialize_scene(*w, s), test_data::serialize_scene(*a, s)) << "batch " << b << " scene " << s;
      EXPECT_EQ(test_data::serialize_scene(*w, 2 + s), test_data::serialize_scene(*c, s)) << "batch " << b;
    }
    EXPECT_EQ(w->sample_index[2], c->sample_index[0]);
    EXPECT_EQ(w->segment_count, a->segment_count + c->segment_count);
  }
}

TEST_F(PretrainLoaderTest, ResumeStartsAtTheGivenPosition) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.batch_size = 2;
  lp.workers = 2;
  const auto from_start = run(dataset, lp, 6);
  ASSERT_EQ(from_start.size(), 6u);
  lp.start_epoch = 1;
  lp.start_batch = 1;  // linear position 4
  PretrainLoader resumed(dataset, lp);
  EXPECT_EQ(resumed.epoch(), 1);
  EXPECT_EQ(resumed.batch_in_epoch(), 1);
  const auto b4 = resumed.next();
  ASSERT_TRUE(b4);
  EXPECT_EQ(b4->epoch, 1);
  EXPECT_EQ(b4->batch_in_epoch, 1);
  EXPECT_EQ(test_data::serialize(*b4), from_start[4]);
  EXPECT_EQ(test_data::serialize(*resumed.next()), from_start[5]);
  EXPECT_EQ(resumed.epoch(), 2);
  EXPECT_EQ(resumed.batch_in_epoch(), 0);
  // A start batch at the end of an epoch is the next epoch's first.
  lp.start_epoch = 0;
  lp.start_batch = 3;
  PretrainLoader rolled(dataset, lp);
  EXPECT_EQ(rolled.epoch(), 1);
  EXPECT_EQ(test_data::serialize(*rolled.next()), from_start[3]);
}

TEST_F(PretrainLoaderTest, SkipToMovesThePositionBothWays) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.batch_size = 2;
  lp.workers = 0;
  const auto reference = run(dataset, lp, 7);
  ASSERT_EQ(reference.size(), 7u);
  for (int workers : {0, 2}) {
    lp.workers = workers;
    lp.prefetch_batches = 3;
    PretrainLoader loader(dataset, lp);
    EXPECT_EQ(test_data::serialize(*loader.next()), reference[0]);
    loader.skip_to(1, 2);  // forwards past the prefetched batches: linear 5
    EXPECT_EQ(test_data::serialize(*loader.next()), reference[5]) << workers << " workers";
    loader.skip_to(0, 1);  // backwards
    EXPECT_EQ(test_data::serialize(*loader.next()), reference[1]) << workers << " workers";
    EXPECT_EQ(test_data::serialize(*loader.next()), reference[2]) << workers << " workers";
    loader.skip_to(0, 3);  // the next epoch's first batch
    EXPECT_EQ(loader.epoch(), 1);
    EXPECT_EQ(test_data::serialize(*loader.next()), reference[3]) << workers << " workers";
    EXPECT_THROW(loader.skip_to(-1, 0), UsageError);
  }
}

TEST_F(PretrainLoaderTest, StopsAfterTheLastEpoch) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.batch_size = 3;
  lp.workers = 2;
  lp.epochs = 2;
  PretrainLoader loader(dataset, lp);
  int batches = 0;
  while (auto b = loader.next()) {
    EXPECT_EQ(b->epoch, batches / 2);
    ++batches;
  }
  EXPECT_EQ(batches, 4);
  EXPECT_FALSE(loader.next());
}

TEST_F(PretrainLoaderTest, WorkerErrorReachesNextNamingTheFrame) {
  use_private_dataset();
  // Corrupt every frame's cluster cache except none: the first batch fails whichever frames it holds.
  for (int f = 0; f < 7; ++f) {
    const auto clu = ds_.paths.clusters / (std::string(1, 'f').append(std::to_string(f)) + ".clu");
    const auto bytes = test::read_bytes(clu);
    write_file_atomic(clu, bytes.substr(0, bytes.size() - 5));
  }
  PretrainDataset dataset(ds_.paths, params_);
  for (int workers : {0, 2}) {
    PretrainLoaderParams lp;
    lp.batch_size = 2;
    lp.workers = workers;
    PretrainLoader loader(dataset, lp);
    const auto first = loader.batch_indices(0, 0).front();
    const std::string frame = dataset.frame(first).id;
    try {
      loader.next();
      ADD_FAILURE() << "no error with " << workers << " workers";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("(frame " + frame + ")"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(frame + ".clu"), std::string::npos) << e.what();
    }
    EXPECT_THROW(loader.next(), Error);  // stays failed
  }
}

TEST_F(PretrainLoaderTest, SkipBadKeepsTheRunGoingAndCounts) {
  use_private_dataset();
  const auto clu = ds_.paths.clusters / "f3.clu";
  const auto bytes = test::read_bytes(clu);
  write_file_atomic(clu, bytes.substr(0, bytes.size() - 5));
  params_.skip_bad = true;
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.batch_size = 7;
  lp.workers = 1;
  PretrainLoader loader(dataset, lp);
  const auto batch = loader.next();
  ASSERT_TRUE(batch);
  EXPECT_EQ(batch->scenes(), 7);
  EXPECT_EQ(batch->skipped_bad, 1);
  EXPECT_EQ(std::count(batch->frame_id.begin(), batch->frame_id.end(), "f3"), 0);
}

TEST_F(PretrainLoaderTest, DestructorDoesNotWaitForUntakenBatches) {
  PretrainDataset dataset(ds_.paths, params_);
  PretrainLoaderParams lp;
  lp.batch_size = 2;
  lp.workers = 3;
  lp.prefetch_batches = 3;
  // A hang here is caught by the CTest timeout; no wall-clock assertion (the CI machine is shared).
  {
    PretrainLoader never_used(dataset, lp);
  }
  {
    PretrainLoader used_once(dataset, lp);
    ASSERT_TRUE(used_once.next());
  }
}

TEST(AllocatorTuning, TakesEffectOnGlibc) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "sanitizers replace malloc; mallopt has no effect there";
#elif defined(__GLIBC__)
  EXPECT_TRUE(keep_freed_memory_for_reuse());
  EXPECT_TRUE(keep_freed_memory_for_reuse());  // idempotent
#else
  EXPECT_FALSE(keep_freed_memory_for_reuse());
#endif
}

}  // namespace
}  // namespace psa::trainer
