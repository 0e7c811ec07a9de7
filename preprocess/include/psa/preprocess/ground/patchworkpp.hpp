#pragma once
// Patchwork++ ground segmentation: concentric zone model, reflected-noise removal (RNR), region-wise
// vertical plane fitting (R-VPF), region-wise ground plane fitting (R-GPF), adaptive ground likelihood
// estimation (A-GLE) and temporal ground revert (TGR). Returns indices into the input cloud.
//
// State: one PatchworkPP object per sequence. A-GLE's elevation/flatness histories and the adapted sensor
// height carry over from frame to frame (as in the upstream library when one object is reused); call
// reset() between sequences, or use a fresh object / `stateless = true` for per-frame behaviour (which is
// what the PSA-SSL reference code effectively runs, since it builds a new object per frame).
#include <cstdint>
#include <memory>
#include <vector>

#include "psa/common/point_cloud.hpp"
#include "psa/preprocess/ground/patchworkpp_params.hpp"

namespace psa::preprocess {

// Why a point ended up where it did; kept per point for debugging and evaluation.
enum class GroundReason : std::uint8_t {
  ground = 0,          // a ground patch (or reverted by TGR, or RANSAC refinement)
  nonfinite,           // NaN/Inf coordinate: never ground
  out_of_range,        // xy range outside (min_range, max_range]
  reflected_noise,     // removed by RNR
  sparse_patch,        // its patch had fewer than num_min_pts points
  vertical,            // removed by R-VPF as part of a vertical structure
  above_plane,         // outlier of its patch's ground plane
  rejected_patch,      // plane not upright, heading test, elevated and not flat, or TGR not reverted
};

struct GroundSegmentation {
  std::vector<std::uint32_t> ground;     // indices of ground points, ascending
  std::vector<std::uint32_t> nonground;  // indices of the other points, ascending
  std::vector<GroundReason> reason;      // per input point
  double sensor_height_used = 0;         // m, the height this frame was segmented with
};

class PatchworkPP {
 public:
  explicit PatchworkPP(PatchworkppParams params = {});

  // Segments one frame. Non-finite points and points out of range are non-ground, never an error.
  GroundSegmentation estimate(const PointCloud& cloud);
  // Same, reusing `out`'s buffers (for batch loops).
  void estimate(const PointCloud& cloud, GroundSegmentation& out);

  // Forgets the A-GLE state (start of a new sequence).
  void reset();
  // When true, every call behaves like a fresh object (no A-GLE carry-over).
  void set_stateless(bool stateless) { stateless_ = stateless; }

  const PatchworkppParams& params() const { return params_; }
  double current_sensor_height() const { return sensor_height_; }
  const std::vector<double>& elevation_thresholds() const { return elevation_thr_; }
  const std::vector<double>& flatness_thresholds() const { return flatness_thr_; }

 private:
  struct Impl;
  struct ImplDeleter {
    void operator()(Impl*) const;
  };
  void update_thresholds();

  PatchworkppParams params_;
  bool stateless_ = false;
  double sensor_height_;
  std::vector<double> elevation_thr_, flatness_thr_;
  std::vector<std::vector<double>> elevation_hist_, flatness_hist_;
  std::unique_ptr<Impl, ImplDeleter> impl_;  // reusable work buffers
};

}  // namespace psa::preprocess
