#pragma once
// Small SemanticKITTI-layout datasets for the psa-fitboxes and psa-view end-to-end tests, with cluster caches
// written directly (labels known by construction) and GT boxes beside the frames.
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::test {

struct BoxScene {
  PointCloud cloud;
  std::vector<std::int32_t> labels;  // -2 ground, -1 noise, 0..2 cars, 3 a floating blob
};

// Ground plane at z = -1.7, three cars (L-shaped views, 4.2 x 1.8 m, headings varying with `seed`), a blob
// floating 2 m up and a little noise.
BoxScene box_scene(unsigned seed);

// Writes `frames` frames of sequence 00 under `root` (velodyne/*.bin, boxes/*.json with the three cars) and
// their cluster caches under `clusters` (CLUSTERS/00/NNNNNN.clu).
void make_box_dataset(const std::filesystem::path& root, const std::filesystem::path& clusters, int frames);

// Rewrites the cluster cache of one frame with `labels` (provenance as make_box_dataset writes it, but
// with `params_hash`).
void write_clusters(const std::filesystem::path& root, const std::filesystem::path& clusters, int frame,
                    const std::vector<std::int32_t>& labels, std::uint64_t params_hash = 77);


std::string frame_name(int frame);  // "000007"

}  // namespace psa::test
