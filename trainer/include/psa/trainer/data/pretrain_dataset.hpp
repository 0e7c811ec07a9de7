#pragma once
// The pretraining dataset: the frames of a dataset folder that have both preprocessing caches, and the sampler
// that turns one of them into two augmented, voxelised views. load() depends only on its arguments,
// never on the calling thread or on earlier calls, so any number of loader threads give identical samples.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "psa/augment/pipeline.hpp"
#include "psa/augment/scene.hpp"
#include "psa/data/frame.hpp"
#include "psa/trainer/data/frame_scene.hpp"
#include "psa/trainer/data/pretrain_data_params.hpp"
#include "psa/trainer/voxelize.hpp"

namespace psa::trainer {

struct PretrainDataPaths {
  std::filesystem::path dataset;   // dataset folder, point file or frame list (data::discover_frames)
  std::filesystem::path clusters;  // cluster cache folder written by psa-cluster (<id>.clu)
  std::filesystem::path boxes;     // box cache folder written by psa-fitboxes (<id>.box)
};

// One augmented, voxelised view of a sample.
struct SampleView {
  Voxelization voxels;                       // rows in ascending coordinate order (subtract_min_coordinate applied)
  std::vector<std::int32_t> voxel_cluster;   // per voxel row: cluster id of its representative point, or -1
  std::vector<augment::SceneBox> boxes;      // boxes of this view (clusters that kept > min_box_points points)
};

struct PretrainSample {
  std::int64_t requested_index = 0;  // the dataset index asked for
  std::int64_t index = 0;            // the index actually loaded (differs after a replacement)
  std::string frame_id;              // id of the loaded frame
  SampleView query, key;             // the two views
  int beam_view = -1;                // 0 query, 1 key got the beam-pattern augmentation; -1 neither
  std::string beam_sensor;           // sensor drawn for it
  int replacements = 0;              // samples replaced because a view had no cluster point
  int skipped_bad = 0;               // frames replaced because they failed to load (skip_bad only)
  double load_ms = 0;                // wall time of this load, all attempts
};

class PretrainDataset {
 public:
  // Discovers the frames and checks that each has both cache files (existence only: freshness is checked on load,
  // as it needs the frame's hash). Without skip_bad the first frame lacking a cache is a psa::Error naming it and
  // the missing file; with skip_bad such frames are left out and counted. No frame left -> psa::Error. Invalid
  // parameters -> psa::UsageError.
  PretrainDataset(PretrainDataPaths paths, PretrainDataParams params);

  std::int64_t size() const { return static_cast<std::int64_t>(frames_.size()); }
  const psa::data::FrameRef& frame(std::int64_t index) const;
  const std::vector<psa::data::FrameRef>& frames() const { return frames_; }
  const PretrainDataParams& params() const { return params_; }
  const PretrainDataPaths& paths() const { return paths_; }
  const augment::ViewPipeline& pipeline() const { return pipeline_; }
  const augment::SmallObjectDatabase& small_objects() const { return small_objects_; }
  // Frames left out at open time (skip_bad), with the reason of each.
  const std::vector<std::string>& skipped_at_open() const { return skipped_at_open_; }
  // Frames replaced at load time so far (skip_bad), over every thread; for logs.
  std::int64_t skipped_at_load() const { return skipped_at_load_.load(); }

  // The seed load() should get for dataset index `index` in `epoch`: a function of (params.seed, epoch, index).
  std::uint64_t draw_seed(std::int64_t epoch, std::int64_t index) const;

  // Reads the frame and caches, samples two views, masks boxes with <= min_box_points points, replaces the sample
  // while a view has no cluster point (or, with skip_bad, the frame fails to load), and voxelises both views.
  // Thread-safe. Throws psa::Error naming the frame and file; psa::UsageError for an index out of range.
  PretrainSample load(std::int64_t index, std::uint64_t draw_seed) const;

  // The unaugmented scene of one frame (checks as load()); for previews and other loaders.
  FrameScene read_scene(std::int64_t index) const;

 private:
  void build_small_object_database();

  PretrainDataPaths paths_;
  PretrainDataParams params_;
  augment::TwoViewParams two_view_;
  VoxelizeParams voxelize_;
  augment::ViewPipeline pipeline_;
  augment::SmallObjectDatabase small_objects_;  // filled when data.small_object_sampling.enabled
  std::vector<psa::data::FrameRef> frames_;
  std::vector<std::string> skipped_at_open_;
  mutable std::atomic<std::int64_t> skipped_at_load_{0};
};

}  // namespace psa::trainer
