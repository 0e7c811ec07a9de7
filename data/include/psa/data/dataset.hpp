#pragma once
// Dataset discovery: from a path (and a format, auto by default) to the sorted list of frames, each with a stable
// unique id that names its caches (CACHE_DIR/<id>.<ext>, so an id holds at most one '/').
//
// Layouts (docs/datasets.md):
//   SemanticKITTI  <root>/sequences/XX/velodyne/NNNNNN.bin (+ labels/NNNNNN.label)       id "XX/NNNNNN"
//                  (root may also be sequences/ itself or one sequences/XX folder)
//   nuScenes       <root>/samples/LIDAR_TOP/<name>.pcd.bin (+ lidarseg/<version>/<token>_lidarseg.bin)  id <name>
//   flat folder    <dir>/<name>.{bin,pcd.bin,npy,pcd,ply} (+ <name>.label, <file>.ring.u16)  id <name>
//   sequence dirs  <dir>/<seq>/<name>.{...} when <dir> itself holds no frames               id "<seq>/<name>"
//   frame list     a text file (or "-" for stdin): one path per line, '#' comment lines and blank lines
//                  ignored, relative paths relative to the list's folder
#include <filesystem>
#include <istream>
#include <string>
#include <string_view>
#include <vector>

#include "psa/data/frame.hpp"

namespace psa::data {

struct DiscoveryParams {
  FrameFormat format = FrameFormat::automatic;  // restricts the files listed and forces their reader; auto = by
                                                // layout and file name
  std::filesystem::path labels_dir;  // if set, labels are <labels_dir>/<id>.label|.npy|.bin when present (e.g.
                                     // Waymo <tag>_labels/); empty = labels found by the layout
  std::string nuscenes_version;      // lidarseg/<version>/ to search, e.g. "v1.0-trainval"; empty = all present
};

// Lists the frames at `path`: a dataset folder, a single point file, a frame-list file, or "-" (stdin list).
// Throws psa::Error for a missing path, a folder without frames, a missing listed file or a duplicate id (the
// message names both files).
std::vector<FrameRef> discover_frames(const std::filesystem::path& path, const DiscoveryParams& params = {});

// Reads a frame list: one path per line; leading/trailing whitespace trimmed; blank lines and lines starting with
// '#' ignored; relative paths resolved against `base_dir`. `list_name` names the list in errors ("<list>:<line>").
// Ids follow the file's layout (SemanticKITTI sequences/XX/velodyne/NNNNNN.bin -> "XX/NNNNNN", else the stem).
// An empty list gives an empty result.
std::vector<FrameRef> read_frame_list(std::istream& in, const std::string& list_name,
                                      const std::filesystem::path& base_dir, const DiscoveryParams& params = {});

// The FrameRef for one point file, with id, labels and ring side file found by its layout.
FrameRef frame_ref_for_file(const std::filesystem::path& points, const DiscoveryParams& params = {});

// Throws psa::Error (naming `file` if given) unless `id` is usable as a relative cache path: non-empty, at most
// one '/', no empty, "." or ".." component, no backslash or control character.
void check_frame_id(const std::string& id, const std::string& file = "");

// Sorts by id and rejects duplicate ids, naming both files.
void sort_frames(std::vector<FrameRef>& frames);

// The frames of `frames` whose id or path (as given or canonical) is listed in the file `list` ("-" = stdin; one
// entry per line, blank lines and '#' comments ignored), in dataset order. An entry that is not a frame of the
// dataset is a psa::UsageError naming it and the list.
std::vector<FrameRef> select_frames(const std::vector<FrameRef>& frames, const std::string& list);

// CACHE_DIR/<id>.<extension> ("ext" or ".ext"); checks the id.
std::filesystem::path cache_path(const std::filesystem::path& cache_dir, const std::string& frame_id,
                                 std::string_view extension);

}  // namespace psa::data
