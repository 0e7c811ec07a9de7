// Times psa-synth's renderer: builds one scene and renders frames of it on one thread, reporting
// milliseconds per frame (scene construction excluded, file writing excluded). scripts/bench_synth.sh runs it.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include <CLI/CLI.hpp>

#include "psa/common/cli.hpp"
#include "psa/data/sensor_model.hpp"
#include "psa/synth/ray_caster.hpp"
#include "psa/synth/scene_generator.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Time the psa-synth renderer (one thread)", "psa-synth-bench"};
  psa::cli::CommonOptions common;
  std::string sensor_name = "v64";
  int frames = 10, scenes = 3;
  std::uint64_t seed = 0;
  app.add_option("--sensor", sensor_name, "Sensor from data/sensors/sensors.yaml");
  app.add_option("--frames", frames, "Frames rendered per scene")->check(CLI::PositiveNumber);
  app.add_option("--scenes", scenes, "Scenes (sequences) to time")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "Base seed");
  psa::cli::add_common_options(app, common, false, false);
  return psa::cli::run(app, argc, argv, common, [&] {
    const auto& sensor = psa::data::sensor_by_name(sensor_name);
    std::vector<double> ms;
    std::size_t points = 0;
    for (int s = 0; s < scenes; ++s) {
      psa::synth::Rng scene_rng(psa::synth::derive_seed(seed, 1, static_cast<std::uint64_t>(s)));
      const psa::synth::Scene scene = psa::synth::generate_scene({}, sensor, frames, scene_rng);
      for (int f = 0; f < frames; ++f) {
        psa::synth::Rng rng(psa::synth::derive_seed(seed, 2, static_cast<std::uint64_t>(s), static_cast<std::uint64_t>(f)));
        const auto t0 = std::chrono::steady_clock::now();
        const auto frame = psa::synth::render_frame(scene, sensor, f / sensor.frame_rate_hz, {}, rng);
        const auto t1 = std::chrono::steady_clock::now();
        ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        points += frame.cloud.size();
      }
    }
    std::sort(ms.begin(), ms.end());
    double mean = 0;
    for (double v : ms) mean += v;
    mean /= static_cast<double>(ms.size());
    std::printf("sensor %s  rays/frame %zu  frames %zu  points/frame %.0f\n", sensor.short_name.c_str(), sensor.rays(),
                ms.size(), static_cast<double>(points) / static_cast<double>(ms.size()));
    std::printf("ms/frame  min %.1f  median %.1f  mean %.1f  max %.1f\n", ms.front(), ms[ms.size() / 2], mean, ms.back());
    return 0;
  });
}
