// The loader on datasets made by the real preprocessing tools (psa-synth -> psa-cluster -> psa-fitboxes) and on a
// real SemanticKITTI frame, with the reference pipeline and beam augmentation: what a training run sees. Also
// prints the load time per sample that docs/training.md (section "Data loader") quotes.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "pretrain_test_data.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/trainer/data/pretrain_collate.hpp"
#include "psa/trainer/data/pretrain_loader.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;

namespace psa::trainer {
namespace {

bool have_tools(std::initializer_list<const char*> names) {
  for (const auto* n : names)
    if (!fs::exists(test::tool(n))) return false;
  return true;
}

// Mean wall time of load() over `count` draws, milliseconds.
double mean_load_ms(const PretrainDataset& dataset, int count) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < count; ++i) dataset.load(i % dataset.size(), dataset.draw_seed(0, i));
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / count;
}

void expect_sane(const PretrainBatch& batch, std::int64_t max_voxels) {
  for (const PretrainView* v : {&batch.query, &batch.key}) {
    for (const auto& s : v->scenes) {
      EXPECT_GT(s.voxels(), 0);
      EXPECT_LE(s.voxels(), max_voxels);
    }
    EXPECT_EQ(static_cast<std::int64_t>(v->voxel_segment.size()), v->voxel_offset.back());
    EXPECT_EQ(v->segment_box.size(), static_cast<std::size_t>(batch.segment_count) * kBoxValues);
  }
  EXPECT_GT(batch.segment_count, 0);
}

TEST(PretrainTools, SynthClusterFitboxesDatasetLoads) {
  if (!have_tools({"psa-synth", "psa-cluster", "psa-fitboxes"}))
    GTEST_SKIP() << "psa-synth, psa-cluster or psa-fitboxes not built in " << test::bin_dir();
  test::TempDir tmp;
  const auto ds = tmp / "ds", clu = tmp / "clu", box = tmp / "box";
  for (const std::string& cmd :
       {test::tool("psa-synth") + " -q -o " + ds.string() + " --sequences 1 --frames 2 --sensor v32 -j 1",
        test::tool("psa-cluster") + " -q -j 1 " + ds.string() + " -o " + clu.string(),
        test::tool("psa-fitboxes") + " -q -j 1 " + ds.string() + " --clusters " + clu.string() + " -o " + box.string()}) {
    const auto r = test::run_command(cmd);
    ASSERT_EQ(r.exit_code, 0) << cmd << "\n" << r.err;
  }
  PretrainDataset dataset({ds, clu, box}, PretrainDataParams{});
  ASSERT_EQ(dataset.size(), 2);
  EXPECT_EQ(dataset.frame(0).id, "00/000000");
  PretrainLoaderParams lp;
  lp.batch_size = 2;
  lp.workers = 1;
  PretrainLoader loader(dataset, lp);
  const auto batch = loader.next();
  ASSERT_TRUE(batch);
  expect_sane(*batch, 20000);
  const double ms = mean_load_ms(dataset, 2);
  std::printf("[ timing ] synthetic v32 frame (%zu points): %.1f ms per sample (load + two views + voxelise)\n",
              dataset.read_scene(0).scene.size(), ms);
  RecordProperty("synthetic_load_ms", std::to_string(ms));
}

TEST(PretrainTools, RealSemanticKittiFrameLoads) {
  PSA_REQUIRE_REAL_FRAME(frame, "semkitti_00_000000.bin");
  test::TempDir tmp;
  // A frame list names the real file in place (never copied).
  write_file_atomic(tmp / "frames.txt", frame.string() + "\n");
  test_data::write_caches_from_instances(frame, tmp / "clu" / "semkitti_00_000000.clu",
                                         tmp / "box" / "semkitti_00_000000.box");
  PretrainDataParams p;
  p.format = "kitti";
  PretrainDataset dataset({tmp / "frames.txt", tmp / "clu", tmp / "box"}, p);
  ASSERT_EQ(dataset.size(), 1);
  const auto sample = dataset.load(0, dataset.draw_seed(0, 0));
  EXPECT_EQ(sample.frame_id, "semkitti_00_000000");
  EXPECT_NE(sample.beam_view, -1);
  // 124 668 points occupy more than 20000 voxels at 0.1 m: the cap is reached in the plain view.
  const auto view = sample.beam_view == 0 ? sample.key : sample.query;
  EXPECT_EQ(view.voxels.voxels(), 20000);
  std::vector<PretrainSample> samples{sample};
  expect_sane(collate(std::move(samples)), 20000);
  const double ms = mean_load_ms(dataset, 2);
  std::printf("[ timing ] real SemanticKITTI frame (124668 points): %.1f ms per sample\n", ms);
  RecordProperty("real_load_ms", std::to_string(ms));
}

}  // namespace
}  // namespace psa::trainer
