#pragma once
// Low-label splits by a fixed frame interval, as the PSA-SSL reference, so every method fine-tunes on the same frames:
//   SemanticKITTI: every 100th frame = 1 %, every 20th = 5 % (interval = round(100 / percent))
//   nuScenes:      every 100th = 1 %, every 20th = 5 % (the reference samples scenes; our frame lists carry no
//                  scene, so frames are sampled: docs/finetune.md)
//   Waymo:         every 15th = 1 %, every 3rd = 5 % (interval = round(15 / percent))
// The interval restarts at the first frame of every sequence (the id part before '/'), so each sequence
// contributes its frames 0, k, 2k, ... Plain C++.
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "psa/data/frame.hpp"

namespace psa::trainer::seg {

struct LabelSplitParams {
  double percent = 1.0;               // share of labelled frames, (0, 100]; 1 and 5 are the paper's splits
  std::string dataset = "semantickitti";  // learning-map name: semantickitti | nuscenes | waymo
  int interval = 0;                   // frame interval; 0 = derived from dataset and percent (above)
};

// The frame interval for a dataset and percentage. Throws psa::UsageError for a percent outside (0, 100] or an
// unknown dataset (listing the names).
int label_interval(const std::string& dataset, double percent);

struct LabelSplit {
  int interval = 1;                  // every interval-th frame of each sequence is labelled
  std::vector<std::size_t> frames;   // indices into the frame list given, ascending
};

// Selects the labelled frames of `frames` (which must be sorted by id, as discover_frames returns them).
// Throws psa::UsageError for bad params; an empty list gives an empty split.
LabelSplit select_label_split(const std::vector<data::FrameRef>& frames, const LabelSplitParams& params);

// The learning-map name for a frame list: `configured` itself unless it is "auto", else from the first frame's
// format (nuScenes -> nuscenes, Waymo -> waymo, anything else and an empty list -> semantickitti).
std::string resolve_learning_map(const std::string& configured, const std::vector<data::FrameRef>& frames);

// The sequence of a frame id: the part before the first '/', or "" when there is none.
std::string sequence_of(const std::string& frame_id);

// The frames whose sequence is one of `sequences` (two-digit names, "08"); an empty list keeps every frame.
// Frames without a sequence are kept only when `sequences` is empty.
std::vector<data::FrameRef> filter_sequences(const std::vector<data::FrameRef>& frames, const std::vector<int>& sequences);

// "00" for 0, "10" for 10 (SemanticKITTI folder names).
std::string sequence_name(int sequence);

// The split as a text file: '#' header lines (dataset, percent, interval, count), then one frame id per line.
std::string label_split_text(const std::vector<data::FrameRef>& frames, const LabelSplit& split, const LabelSplitParams& params);
// The frame ids of a split file written by label_split_text ('#' and blank lines skipped).
std::vector<std::string> read_label_split_ids(const std::filesystem::path& file);

}  // namespace psa::trainer::seg
