// Load-time benchmark of the pretraining data pipeline (numbers in docs/training.md (section "Data loader")):
//   bench_pretrain_data DATASET CLUSTERS BOXES [samples=8] [workers=2] [lidar_aug=single] [keep_freed_memory=1]
// Prints the mean wall time per sample of PretrainDataset::load() on this thread, then the loader's throughput
// with `workers` prefetch threads over batches of 2 scenes.
#include <chrono>
#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <exception>
#include <string>

#include "psa/trainer/runtime.hpp"
#include "psa/trainer/data/pretrain_loader.hpp"

int main(int argc, char** argv) {
  using clock = std::chrono::steady_clock;
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s DATASET CLUSTERS BOXES [samples] [workers] [lidar_aug] [keep_freed_memory]\n", argv[0]);
    return 2;
  }
  try {
    const int samples = argc > 4 ? std::atoi(argv[4]) : 8;
    const int workers = argc > 5 ? std::atoi(argv[5]) : 2;
    psa::trainer::PretrainDataParams params;
    if (argc > 6) params.lidar_aug = argv[6];
    const bool keep = argc > 7 ? std::atoi(argv[7]) != 0 : true;
    if (keep) psa::trainer::keep_freed_memory_for_reuse();
    psa::trainer::PretrainDataset dataset({argv[1], argv[2], argv[3]}, params);

    double total_ms = 0;
    std::int64_t voxels = 0;
    dataset.load(0, 12345);  // warm-up: page cache, allocator
    for (int i = 0; i < samples; ++i) {
      const auto s = dataset.load(i % dataset.size(), dataset.draw_seed(0, i));
      total_ms += s.load_ms;
      voxels += s.query.voxels.voxels() + s.key.voxels.voxels();
    }
    std::printf("frames %lld, lidar_aug %s, keep_freed_memory %d: %.1f ms per sample (mean of %d), %.0f voxels per view\n",
                static_cast<long long>(dataset.size()), params.lidar_aug.c_str(), keep ? 1 : 0, total_ms / samples,
                samples, static_cast<double>(voxels) / (2.0 * samples));

    psa::trainer::PretrainLoaderParams lp;
    lp.batch_size = 2;
    lp.workers = workers;
    lp.drop_last = false;
    lp.keep_freed_memory = keep;
    psa::trainer::PretrainLoader loader(dataset, lp);
    const int batches = std::max(1, samples / 2);
    const auto t0 = clock::now();
    for (int b = 0; b < batches; ++b) loader.next();
    const double s = std::chrono::duration<double>(clock::now() - t0).count();
    std::printf("loader, %d workers: %.1f samples/s (%d batches of 2)\n", workers, 2.0 * batches / s, batches);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_pretrain_data: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
