// psa-ground: Patchwork++ ground segmentation of frames, with optional scoring against SemanticKITTI labels
// (strict and Patchwork protocols), agreement with a reference ground mask, and int32 index export.
#include <filesystem>
#include <string>
#include <vector>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/data/frame_format.hpp"
#include "psa/preprocess/ground/ground_run.hpp"
#include "psa/preprocess/ground/patchworkpp.hpp"

namespace fs = std::filesystem;
using namespace psa;

int main(int argc, char** argv) {
  CLI::App app{"Patchwork++ ground segmentation of LiDAR frames (docs/ground.md)", "psa-ground"};
  cli::CommonOptions common;
  preprocess::GroundRunOptions o;
  cli::add_common_options(app, common, true, false);
  app.add_option("frames", o.inputs, "Point files (.bin, .pcd.bin, .npy, .pcd, .ply), processed in order as one sequence")
      ->required();
  app.add_option("--format", o.format, "Frame format: " + data::frame_format_choices());
  app.add_option("--preset", o.preset, "Parameter preset: upstream or reference-code")
      ->check(CLI::IsMember(preprocess::patchworkpp_preset_names()));
  app.add_option("--sensor-height", o.sensor_height, "Sensor height above ground, m (overrides preset and config)");
  app.add_option("--z-offset", o.z_offset, "Added to every z before segmentation, m");
  app.add_option("--intensity-scale", o.intensity_scale, "Multiplies intensity before segmentation (RNR uses 0-1)");
  app.add_flag("--stateless", o.stateless, "Fresh A-GLE state for every frame (no carry-over between frames)");
  app.add_flag("--eval", o.eval, "Score against SemanticKITTI labels (strict and Patchwork protocols)");
  app.add_flag("--json", o.json, "One JSON object per frame on stdout, then a summary object");
  app.add_option("--out-i32", o.out_i32, "Write <stem>.ground.i32 (int32 ground indices) into this folder");
  app.add_option("--reference", o.reference, "Folder of reference <stem>.ground.i32 masks to report agreement with");

  return cli::run(app, argc, argv, common, [&]() -> int {
    auto params = preprocess::patchworkpp_preset(o.preset);
    preprocess::bind_params(params).apply(common.config_tree());
    if (o.sensor_height >= 0) params.sensor_height = o.sensor_height;
    return preprocess::run_ground_frames(o, params);
  });
}
