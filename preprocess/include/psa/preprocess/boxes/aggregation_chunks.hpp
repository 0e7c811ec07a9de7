#pragma once
// psa-fitboxes --aggregate's unit of work: the frames of one sequence in blocks of `chunk_frames` scans
// (scan index / chunk_frames), each block read, linked and fitted once (temporal_aggregation.hpp). The batch runs one
// unit per sequence (--shard splits by sequence), so a block is only ever touched by the worker of its sequence.
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/error.hpp"
#include "psa/data/frame.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"
#include "psa/preprocess/boxes/temporal_aggregation.hpp"

namespace psa::preprocess {

// One frame of a processed block: its box records, and what was read when the frames are kept (for --eval).
struct ChunkFrame {
  std::uint64_t point_count = 0;  // points of the frame
  data::Frame frame;              // empty unless keep_frames
  cache::ClusterCache clusters;   // empty unless keep_frames
  FrameBoxes boxes;
  std::size_t aggregated = 0;     // records fitted on a track's union
  double ms_link = 0, ms_union = 0;  // the block's linking and union fits (on its first frame only)
};

class AggregationChunks {
 public:
  // `poses[i]` is frames[i]'s LiDAR pose (data::frame_poses); every frame must have one and lie in a sequence.
  // `keep_frames`: keep every frame's cloud and labels with its records; otherwise a block holds only its
  // clustered points while it is processed, and the records after.
  AggregationChunks(const std::vector<data::FrameRef>& frames, const std::vector<std::optional<Eigen::Isometry3d>>& poses,
                    std::filesystem::path clusters_dir, AggregationParams params, bool keep_frames);

  // Hash of the block's cluster caches (their content ids, in scan order) and poses: a frame's boxes depend on
  // all of them. psa::Error naming the cache when one of the block's cluster caches is missing or unreadable.
  std::uint64_t dependency_of(const std::string& frame_id);

  // The frame's data and boxes. The first call for a block reads and fits the whole block with `boxer` and frees
  // the sequence's other blocks; an error while doing so (naming the file and frame that failed) is thrown again
  // for every frame of the block.
  std::shared_ptr<const ChunkFrame> frame(const std::string& frame_id, FrameBoxer& boxer);

 private:
  struct Block {
    std::vector<std::size_t> members;  // positions in frames_, in scan order
    std::optional<std::uint64_t> dependency;
    std::vector<std::shared_ptr<ChunkFrame>> loaded;  // parallel to members once processed
    std::optional<Error> failure;
  };
  void process(Block& block, FrameBoxer& boxer);

  std::vector<data::FrameRef> frames_;
  std::vector<Eigen::Isometry3d> poses_;
  std::filesystem::path clusters_dir_;
  AggregationParams params_;
  bool keep_frames_ = false;
  std::vector<Block> blocks_;
  std::map<std::string, std::pair<std::size_t, std::size_t>> where_;  // frame id -> block, position in block
  std::map<std::string, std::vector<std::size_t>> blocks_of_sequence_;
};

}  // namespace psa::preprocess
