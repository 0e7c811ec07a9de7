#pragma once
// Writes a synthetic dataset in the SemanticKITTI layout:
//   <out>/sequences/XX/velodyne/NNNNNN.bin   float32 x, y, z, intensity
//   <out>/sequences/XX/labels/NNNNNN.label   uint32 semantic | instance << 16
//   <out>/sequences/XX/boxes/NNNNNN.json     GT boxes of every instance in range (psa/data/boxes_json.hpp)
//   <out>/sequences/XX/meta.json             generator, sensor, sensor height, seeds, parameters
//   <out>/sequences/XX/poses.txt             sensor pose per frame (3x4 row-major, scene frame), KITTI style
// and, with `kitti`, the same frames in the KITTI 3D object layout (kitti_export.hpp):
//   <out>/kitti/training/{velodyne,label_2,calib}/NNNNNN.*, <out>/kitti/training/frames.txt (NNNNNN XX/NNNNNN),
//   <out>/kitti/ImageSets/train.txt; NNNNNN = sequence x frames + frame
// Frames are rendered in parallel; each frame's randomness comes from derive_seed(seed, sequence, frame),
// so the files are byte-identical for any number of jobs. Within a frame the .label and .json are written
// before the .bin, each atomically, so a .bin present means the frame is complete.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

#include "psa/synth/kitti_export.hpp"
#include "psa/synth/ray_caster.hpp"
#include "psa/synth/scene_generator.hpp"

namespace psa::synth {

struct DatasetOptions {
  std::filesystem::path out;     // dataset root (sequences/ goes below it)
  int sequences = 2;             // number of sequences (README default: 2 x 20 frames)
  int first_sequence = 0;        // number of the first sequence folder
  int frames = 20;               // frames per sequence
  std::string sensor = "v64";    // sensor name from data/sensors/sensors.yaml
  std::uint64_t seed = 0;        // base seed; every scene and frame derives its own from it
  int jobs = 1;                  // worker threads
  SceneParams scene;             // scene generator knobs
  RenderParams render;           // renderer knobs
  bool kitti = false;            // also write the KITTI object layout under <out>/kitti
  KittiExportParams kitti_params;  // its virtual camera's image and the labelling rules
};

struct DatasetSummary {
  std::size_t frames = 0;        // frames written
  std::size_t points = 0;        // points written over all frames
  std::size_t boxes = 0;         // boxes written over all frames
};

// Throws psa::UsageError for invalid options (unknown sensor, frames < 1, ...), psa::Error for I/O failures
// (with the offending path). `on_frame` is called once per written frame, from worker threads.
DatasetSummary write_dataset(const DatasetOptions& options, const std::function<void()>& on_frame = {});

// "00", "01", ... for sequence folders, "000000" for frames.
std::string sequence_name(int sequence);
std::string frame_name(int frame);
// The KITTI object id of a frame: sequence x frames + frame, six digits.
std::string kitti_frame_id(int sequence, int frame, int frames_per_sequence);

}  // namespace psa::synth
