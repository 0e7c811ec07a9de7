// Times the beam-pattern re-rendering of one real KITTI frame (124k points) into every sensor of the table, on
// one core, and prints our median next to the paper's average of 20 ms per cloud. A program, not a test,
// so CI timings never depend on machine load.
//   psa-augment-bench [frame.bin] [repetitions]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "psa/common/stopwatch.hpp"
#include "psa/augment/beam_render.hpp"
#include "psa/augment/scan_rings.hpp"
#include "psa/data/frame.hpp"

int main(int argc, char** argv) {
  try {
    const std::string path = argc > 1 ? argv[1] : "../shared/data/real/semkitti_00_000000.bin";
    const int repetitions = argc > 2 ? std::max(1, std::atoi(argv[2])) : 50;
    psa::data::FrameRef ref;
    ref.points = path;
    ref.format = psa::data::FrameFormat::kitti;
    const auto frame = psa::data::read_frame(ref);
    std::vector<std::int32_t> labels(frame.cloud.size(), psa::augment::kNoCluster);
    const auto scene = psa::augment::make_scene(frame.cloud, labels, {}, {path, ""});
    std::printf("frame %s: %zu points, %d repetitions per sensor, one core\n", path.c_str(), scene.size(), repetitions);
    std::printf("%-8s %9s %9s %10s %10s %9s\n", "sensor", "median_ms", "min_ms", "out_points", "kept_%", "paper_ms");
    for (const auto& sensor : psa::data::sensor_table()) {
      for (const auto sampling : {psa::augment::PixelSampling::centre, psa::augment::PixelSampling::corner}) {
        psa::augment::RenderParams params;
        params.sampling = sampling;
        std::size_t out_points = 0;
        const psa::RunTimes t = psa::time_runs(repetitions, 0, [&] {
          out_points = psa::augment::render_beam_pattern(scene, sensor, params).source.size();
        });
        const std::string name = sensor.short_name + (sampling == psa::augment::PixelSampling::corner ? "/c" : "");
        std::printf("%-8s %9.3f %9.3f %10zu %10.1f %9.1f\n", name.c_str(), t.median_ms, t.min_ms, out_points,
                    100.0 * static_cast<double>(out_points) / static_cast<double>(scene.size()), 20.0);
      }
    }
    {
      // Identity re-rendering with the recorded rings as rows (scan order), the way to keep a v64 frame whole.
      auto with_rings = scene;
      with_rings.cloud.ring = psa::augment::rings_from_scan_order(with_rings.cloud);
      psa::augment::RenderParams params;
      params.rows_from_source_rings = true;
      std::size_t out_points = 0;
      const psa::RunTimes t = psa::time_runs(repetitions, 0, [&] {
        out_points = psa::augment::render_beam_pattern(with_rings, psa::data::sensor_by_name("v64"), params).source.size();
      });
      std::printf("%-8s %9.3f %9.3f %10zu %10.1f %9.1f\n", "v64/r", t.median_ms, t.min_ms, out_points,
                  100.0 * static_cast<double>(out_points) / static_cast<double>(scene.size()), 20.0);
    }
    std::printf("(/r = rows from the recorded rings; /c = the reference's pixel-corner sampling; paper_ms = PSA-SSL's 20 ms per cloud)\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "psa-augment-bench: error: %s\n", e.what());
    return 1;
  }
}
