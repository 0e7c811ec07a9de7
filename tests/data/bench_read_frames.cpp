// Times read_frame() on the real frames in ../shared/data/real (or a folder given as argv[1]):
//   build-a/bin/bench_read_frames [dataset-path] [repeats]
// Prints one line per frame: points, labels, best-of-N milliseconds and the file throughput; then the same for
// the first frame converted to binary PCD and PLY (written to the system temp folder).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "psa/common/error.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/pcl_formats.hpp"

int main(int argc, char** argv) {
  const char* shared = std::getenv("PSA_SHARED_DIR");
  const std::filesystem::path dataset = argc > 1
                                            ? std::filesystem::path(argv[1])
                                            : std::filesystem::path(shared ? shared : "../shared") / "data" / "real";
  const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 20;
  try {
    const auto t0 = std::chrono::steady_clock::now();
    const auto frames = psa::data::discover_frames(dataset);
    const double discover_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("discover_frames(%s): %zu frames in %.2f ms\n", dataset.c_str(), frames.size(), discover_ms);
    for (const auto& ref : frames) {
      double best = 1e30;
      psa::data::Frame f;
      for (int r = 0; r < repeats; ++r) {
        const auto start = std::chrono::steady_clock::now();
        f = psa::data::read_frame(ref);
        best =
            std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
      }
      std::uintmax_t bytes = std::filesystem::file_size(ref.points);
      if (!ref.labels.empty()) bytes += std::filesystem::file_size(ref.labels);
      if (!ref.rings.empty()) bytes += std::filesystem::file_size(ref.rings);
      std::printf("%-40s %-13s %7zu points  labels %-3s  %6.2f ms  %6.0f MB/s\n", ref.id.c_str(),
                  std::string(psa::data::format_name(f.format)).c_str(), f.cloud.size(), f.has_labels() ? "yes" : "no",
                  best, static_cast<double>(bytes) / 1e6 / (best / 1e3));
    }
    if (!frames.empty()) {
      const psa::data::Frame first = psa::data::read_frame(frames.front());
      const auto tmp = std::filesystem::temp_directory_path();
      const std::filesystem::path pcd = tmp / "bench_read_frames.pcd", ply = tmp / "bench_read_frames.ply";
      psa::data::write_pcd(pcd, first.cloud);
      psa::data::write_ply(ply, first.cloud);
      for (const auto& path : {pcd, ply}) {
        double best = 1e30;
        std::size_t n = 0;
        for (int r = 0; r < repeats; ++r) {
          const auto start = std::chrono::steady_clock::now();
          n = (path == pcd ? psa::data::read_pcd(path) : psa::data::read_ply(path)).cloud.size();
          best = std::min(best,
                          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
        }
        std::printf("%-40s %-13s %7zu points  (PCL)        %6.2f ms  %6.0f MB/s\n", path.filename().c_str(),
                    path.extension().c_str() + 1, n, best,
                    static_cast<double>(std::filesystem::file_size(path)) / 1e6 / (best / 1e3));
        std::filesystem::remove(path);
      }
    }
  } catch (const psa::Error& e) {
    std::fprintf(stderr, "bench_read_frames: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
