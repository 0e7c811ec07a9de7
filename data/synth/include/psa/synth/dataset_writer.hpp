#pragma once
// Writes a synthetic dataset in the SemanticKITTI layout:
//   <out>/sequences/XX/velodyne/NNNNNN.bin   float32 x, y, z, intensity
//   <out>/sequences/XX/labels/NNNNNN.label   uint32 semantic | instance << 16
//   <out>/sequences/XX/boxes/NNNNNN.json     GT boxes of every instance in range (psa/data/boxes_json.hpp)
//   <out>/sequences/XX/meta.json             generator, sensor, sensor height, seeds, parameters
//   <out>/sequences/XX/poses.txt             sensor pose per frame (3x4 row-major, scene frame), KITTI style
// Frames are rendered in parallel; each frame's randomness comes from derive_seed(seed, sequence, frame),
// so the files are byte-identical for any number of jobs. Within a frame the .label and .json are written
// before the .bin, each atomically, so a .bin present means the frame is complete.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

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

}  // namespace psa::synth
