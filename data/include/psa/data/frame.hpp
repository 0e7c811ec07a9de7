#pragma once
// One LiDAR frame read from any supported format: the cloud plus optional per-point labels.
//
// NaN/Inf policy: readers keep non-finite points as they are, so point indices always match the file (and its
// label file). read_frame() counts them into Frame::nonfinite_points; ReadFrameParams::nonfinite = reject turns
// any such point into an error instead. Filtering is left to the caller, which can return indices.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "psa/common/point_cloud.hpp"
#include "psa/data/frame_format.hpp"

namespace psa::data {

// Where a frame lives. Built by dataset discovery (dataset.hpp) or by hand.
struct FrameRef {
  std::string id;                // stable frame id, e.g. "00/000123"; names caches; may be empty when ad hoc
  std::filesystem::path points;  // the point file
  std::filesystem::path labels;  // per-point labels (.label, lidarseg .bin, label .npy); empty if none
  std::filesystem::path rings;   // ring side file (.ring.u16); empty if none
  FrameFormat format = FrameFormat::automatic;  // reader to use; automatic = from the points file name
};

// Raw dataset labels, one entry per point (map them to training ids with learning_map.hpp).
struct PointLabels {
  std::vector<std::uint16_t> semantic;  // raw class id (SemanticKITTI low 16 bits, nuScenes 0-31, Waymo 0-22)
  std::vector<std::uint16_t> instance;  // instance id (SemanticKITTI high 16 bits); all 0 when has_instances is false
  bool has_instances = false;           // the format carries instance ids (only SemanticKITTI .label and PCD 'label')

  std::size_t size() const { return semantic.size(); }
  // Splits SemanticKITTI-style packed uint32 labels.
  static PointLabels from_packed(const std::vector<std::uint32_t>& packed);
  // Semantic ids only; instances all 0.
  static PointLabels from_semantic(std::vector<std::uint16_t> semantic);
};

struct Frame {
  std::string id;                               // FrameRef::id
  FrameFormat format = FrameFormat::automatic;  // the format actually read (never automatic)
  PointCloud cloud;                             // points in file order
  std::optional<PointLabels> labels;            // present when the frame has a label file
  std::size_t nonfinite_points = 0;             // points with a NaN/Inf coordinate or intensity (kept in `cloud`)

  bool has_labels() const { return labels.has_value(); }
};

enum class NonFinitePolicy {
  keep,    // keep NaN/Inf points in place and count them (default: indices stay aligned with the files)
  reject,  // throw psa::Error naming the count and the first such point
};

struct ReadFrameParams {
  NonFinitePolicy nonfinite = NonFinitePolicy::keep;  // what to do with NaN/Inf points; see the note above
  bool rings_from_rows = true;  // organised scans with a ring side file: no-return pixels get their row's ring
                                // (the Ouster sample stores ring 0 for them; ../shared/data/real/README.md)
};

// Reads points, rings and labels. Errors are psa::Error carrying the offending file and the frame id. A label
// file whose count differs from the cloud is an error "labels has X entries, cloud has Y points".
Frame read_frame(const FrameRef& ref, const ReadFrameParams& params = {});

// The format read_frame() would use for `ref`: ref.format, or for automatic the one the points file name implies
// (semantickitti when a .bin comes with labels). Throws psa::Error for an unknown extension.
FrameFormat resolve_frame_format(const FrameRef& ref);

}  // namespace psa::data
