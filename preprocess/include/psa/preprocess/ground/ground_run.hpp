#pragma once
// psa-ground's work as a library call (docs/ground.md): Patchwork++ over a list of point files processed in order
// as one sequence, a line (or JSON object) per frame on stdout with its ground share and time, optionally scored
// against SemanticKITTI labels, compared with reference masks and exported as int32 index files, then a summary.
#include <string>
#include <vector>

#include "psa/preprocess/ground/patchworkpp_params.hpp"

namespace psa::preprocess {

struct GroundRunOptions {
  std::vector<std::string> inputs;  // point files, in sequence order
  std::string format = "auto";
  std::string preset = "upstream";
  double sensor_height = -1;  // < 0: from the preset / config
  double z_offset = 0;        // added to z before segmentation (e.g. -1.6 for the Ouster sample)
  double intensity_scale = 1; // multiplies intensity (RNR's threshold is on KITTI's 0-1 scale)
  bool stateless = false;
  bool eval = false;
  bool json = false;
  std::string out_i32;        // folder for <stem>.ground.i32 exports
  std::string reference;      // folder with reference <stem>.ground.i32 masks
};

// Returns the exit status: 0, or 1 when a frame failed (each failure is logged with its file and the rest go on).
int run_ground_frames(const GroundRunOptions& options, const PatchworkppParams& params);

}  // namespace psa::preprocess
