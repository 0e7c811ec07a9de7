#include "psa/preprocess/boxes/aggregation_chunks.hpp"

#include <algorithm>
#include <cstdio>

#include "psa/common/cache/cache_header.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/error.hpp"
#include "psa/common/hash.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/poses.hpp"

namespace psa::preprocess {

namespace fs = std::filesystem;

AggregationChunks::AggregationChunks(const std::vector<data::FrameRef>& frames, const std::vector<std::optional<Eigen::Isometry3d>>& poses,
                                     fs::path clusters_dir, AggregationParams params, bool keep_frames)
    : frames_(frames), clusters_dir_(std::move(clusters_dir)), params_(params), keep_frames_(keep_frames) {
  params_.validate();
  if (poses.size() != frames.size())
    throw Error("aggregation has " + std::to_string(poses.size()) + " poses for " + std::to_string(frames.size()) + " frames");
  std::map<std::pair<std::string, std::size_t>, std::size_t> block_of;  // (sequence folder, block number) -> block
  std::vector<std::size_t> scan_index(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto position = data::sequence_position(frames[i]);
    if (!position || !poses[i]) throw Error("--aggregate needs a pose for every frame", {frames[i].points.string(), frames[i].id});
    poses_.push_back(*poses[i]);
    scan_index[i] = position->index;
    const std::string sequence = position->sequence_dir.lexically_normal().string();
    const auto key = std::make_pair(sequence, position->index / static_cast<std::size_t>(params_.chunk_frames));
    auto [it, inserted] = block_of.emplace(key, blocks_.size());
    if (inserted) {
      blocks_.emplace_back();
      blocks_of_sequence_[sequence].push_back(it->second);
    }
    blocks_[it->second].members.push_back(i);
  }
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    Block& block = blocks_[b];
    std::sort(block.members.begin(), block.members.end(), [&](std::size_t x, std::size_t y) { return scan_index[x] < scan_index[y]; });
    for (std::size_t k = 0; k < block.members.size(); ++k) where_[frames_[block.members[k]].id] = {b, k};
  }
}

std::uint64_t AggregationChunks::dependency_of(const std::string& frame_id) {
  Block& block = blocks_.at(where_.at(frame_id).first);
  if (block.dependency) return *block.dependency;
  std::string text;
  char line[64];
  for (const std::size_t m : block.members) {
    const fs::path file = data::cache_path(clusters_dir_, frames_[m].id, cache::extension_of(cache::CacheKind::cluster));
    if (!fs::exists(file)) throw Error("no cluster cache for this frame, which --aggregate needs for its neighbours too (run psa-cluster first)", {file.string(), frames_[m].id});
    std::snprintf(line, sizeof line, "%016llx", static_cast<unsigned long long>(cache::content_id(cache::read_cache_header(file))));
    text += frames_[m].id + " " + line;
    const Eigen::Matrix4d& pose = poses_[m].matrix();
    for (int k = 0; k < 16; ++k) {
      std::snprintf(line, sizeof line, " %.17g", pose(k / 4, k % 4));
      text += line;
    }
    text += "\n";
  }
  block.dependency = hash64(text, 0xa66e6a7eULL);
  return *block.dependency;
}

void AggregationChunks::process(Block& block, FrameBoxer& boxer) {
  // One scan at a time: read, fit its own boxes, keep its clustered points; then link and fit the unions.
  std::vector<std::shared_ptr<ChunkFrame>> loaded;
  std::vector<ScanClusters> clusters;
  for (const std::size_t m : block.members) {
    const data::FrameRef& ref = frames_[m];
    const fs::path file = data::cache_path(clusters_dir_, ref.id, cache::extension_of(cache::CacheKind::cluster));
    auto f = std::make_shared<ChunkFrame>();
    try {
      data::Frame frame = data::read_frame(ref);
      cache::ClusterCache cluster_cache = cache::read_cluster_cache(file);
      cache::verify_source(cluster_cache.header, file_identity(ref.points), ref.points, file);
      cache::check_point_count(cluster_cache.header, frame.cloud.size(), file);
      f->point_count = frame.cloud.size();
      clusters.push_back(gather_clusters(frame.cloud, cluster_cache.labels, poses_[m]));
      clusters.back().boxes = boxer.run(frame.cloud, cluster_cache.labels);
      if (keep_frames_) {
        f->frame = std::move(frame);
        f->clusters = std::move(cluster_cache);
      }
    } catch (const Error& e) {
      throw e.with_context({file.string(), ref.id});
    }
    loaded.push_back(std::move(f));
  }
  const AggregationStats stats = aggregate_boxes(std::span<ScanClusters>(clusters), boxer, params_);
  if (!loaded.empty()) {
    loaded.front()->ms_link = stats.ms_link;
    loaded.front()->ms_union = stats.ms_union;
  }
  for (std::size_t k = 0; k < loaded.size(); ++k) {
    loaded[k]->boxes = std::move(clusters[k].boxes);
    for (const cache::BoxRecord& r : loaded[k]->boxes.records) loaded[k]->aggregated += r.aggregated_frames > 0 ? 1 : 0;
  }
  block.loaded = std::move(loaded);
}

std::shared_ptr<const ChunkFrame> AggregationChunks::frame(const std::string& frame_id, FrameBoxer& boxer) {
  const auto [index, position] = where_.at(frame_id);
  Block& block = blocks_[index];
  if (block.failure) throw *block.failure;
  if (block.loaded.empty()) {
    // Free the sequence's other blocks first: only this worker touches them, and they are done.
    const auto position_of = data::sequence_position(frames_[block.members.front()]);
    for (const std::size_t other : blocks_of_sequence_.at(position_of->sequence_dir.lexically_normal().string()))
      if (other != index) blocks_[other].loaded.clear();
    try {
      process(block, boxer);
    } catch (const Error& e) {
      block.failure = e;
      throw;
    }
  }
  return block.loaded[position];
}

}  // namespace psa::preprocess
