// psa-synth: synthetic LiDAR sequences with exact per-point labels and GT boxes, in the SemanticKITTI layout.
#include <algorithm>
#include <cstdio>

#include <CLI/CLI.hpp>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/common/progress.hpp"
#include "psa/data/sensor_model.hpp"
#include "psa/synth/dataset_writer.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Generate synthetic LiDAR sequences (SemanticKITTI layout) with exact labels and GT boxes.\n"
               "Same arguments give byte-identical files for any --jobs. Scene knobs: --set scene.KEY=VALUE "
               "(--list-params).",
               "psa-synth"};
  psa::cli::CommonOptions common;
  psa::synth::DatasetOptions opt;
  std::string out;
  bool list_sensors = false, list_params = false;
  app.add_option("-o,--out", out, "Dataset root to write (sequences/XX/{velodyne,labels,boxes}/...)");
  app.add_option("--sequences", opt.sequences, "Number of sequences")->capture_default_str();
  app.add_option("--first-sequence", opt.first_sequence, "Number of the first sequence folder")->capture_default_str();
  app.add_option("--frames", opt.frames, "Frames per sequence")->capture_default_str();
  app.add_option("--sensor", opt.sensor, "Sensor: v64, v32, o64, nusc32, o128 or a long name")->capture_default_str();
  app.add_option("--seed", opt.seed, "Base random seed")->capture_default_str();
  app.add_flag("--list-sensors", list_sensors, "Print the sensor table and exit");
  app.add_flag("--list-params", list_params, "Print the scene.* and render.* keys for --set and exit");
  app.add_flag("--kitti", opt.kitti, "Also write the KITTI object layout (kitti/training/{velodyne,label_2,calib}) seen by a virtual camera");
  psa::cli::add_common_options(app, common);

  return psa::cli::run(app, argc, argv, common, [&] {
    auto scene_binding = psa::synth::scene_params_binding(opt.scene);
    psa::config::Params render_binding;
    render_binding.add("reflection_rate", &opt.render.reflection_rate, "share of ground returns mirrored below ground")
        .add("floating_rate", &opt.render.floating_rate, "share of rays returning a spurious mid-air point");
    psa::config::Params kitti_binding;
    kitti_binding.add("min_points", &opt.kitti_params.min_points, "LiDAR points an object needs to be labelled; fewer: DontCare")
        .add("partly_occluded", &opt.kitti_params.partly_occluded, "occluded share of the rays through a box from which occlusion is 1")
        .add("largely_occluded", &opt.kitti_params.largely_occluded, "occluded share from which occlusion is 2")
        .add("max_depth", &opt.kitti_params.max_depth, "m along the camera axis: farther objects are not labelled");
    if (list_sensors) {
      for (const auto& s : psa::data::sensor_table())
        std::printf("%-7s %-18s %3d rings x %4d columns, %+.2f..%+.2f deg, %.1f-%.0f m, height %.2f m  %s\n",
                    s.short_name.c_str(), s.name.c_str(), s.channels, s.columns, s.elevations_deg.front(),
                    s.elevations_deg.back(), s.min_range_m, s.max_range_m, s.height_m, s.description.c_str());
      return 0;
    }
    if (list_params) {
      std::printf("# scene.*\n%s# render.*\n%s# kitti.* (with --kitti)\n%s", scene_binding.describe().c_str(), render_binding.describe().c_str(),
                  kitti_binding.describe().c_str());
      return 0;
    }
    if (out.empty()) throw psa::UsageError("--out is required: the folder to write the dataset into");
    const psa::config::Tree tree = common.config_tree();
    psa::config::Params::check_unknown(tree, {{"scene.", &scene_binding}, {"render.", &render_binding}, {"kitti.", &kitti_binding}});
    scene_binding.apply(tree, "scene.");
    render_binding.apply(tree, "render.");
    kitti_binding.apply(tree, "kitti.");
    opt.out = out;
    opt.jobs = common.resolved_jobs();
    (void)psa::data::sensor_by_name(opt.sensor);  // unknown sensors fail before any folder is made
    psa::Progress progress("psa-synth", static_cast<std::size_t>(std::max(0, opt.sequences)) *
                                            static_cast<std::size_t>(std::max(0, opt.frames)),
                           psa::progress_mode_for(common.quiet));
    const auto summary = psa::synth::write_dataset(opt, [&] { progress.advance(); });
    progress.finish();
    psa::log::info("wrote " + std::to_string(summary.frames) + " frames, " + std::to_string(summary.points) +
                   " points, " + std::to_string(summary.boxes) + " boxes to " + out);
    return 0;
  });
}
