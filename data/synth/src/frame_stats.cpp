#include "psa/synth/frame_stats.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <numeric>
#include <unordered_map>

#include "psa/data/kitti.hpp"
#include "psa/synth/semantic_ids.hpp"

namespace psa::synth {

std::vector<std::uint16_t> estimate_rings(const PointCloud& cloud) {
  std::vector<std::uint16_t> ring(cloud.size(), 0);
  std::uint16_t current = 0;
  bool passed_back = false;
  double previous = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const double yaw = std::atan2(cloud.y[i], cloud.x[i]);
    if (i > 0 && passed_back && previous < 0 && yaw >= 0 && cloud.x[i] > 0) {
      ++current;
      passed_back = false;
    }
    if (yaw < -std::numbers::pi / 2) passed_back = true;
    previous = yaw;
    ring[i] = current;
  }
  return ring;
}

namespace {

// Number of 26-connected groups of occupied voxels holding at least `min_points` of the selected points.
std::size_t count_clusters(const PointCloud& c, const std::vector<bool>& use, double voxel, std::size_t min_points) {
  auto key = [](long x, long y, long z) {
    return (static_cast<std::uint64_t>(x + (1 << 20)) << 42) | (static_cast<std::uint64_t>(y + (1 << 20)) << 21) |
           static_cast<std::uint64_t>(z + (1 << 20));
  };
  std::unordered_map<std::uint64_t, std::uint32_t> voxel_index;
  std::vector<std::uint32_t> count;
  std::vector<std::array<long, 3>> cell;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (!use[i] || !c.is_finite(i)) continue;
    const long x = static_cast<long>(std::floor(c.x[i] / voxel)), y = static_cast<long>(std::floor(c.y[i] / voxel)),
               z = static_cast<long>(std::floor(c.z[i] / voxel));
    const auto [it, fresh] = voxel_index.emplace(key(x, y, z), static_cast<std::uint32_t>(count.size()));
    if (fresh) {
      count.push_back(0);
      cell.push_back({x, y, z});
    }
    ++count[it->second];
  }
  std::vector<std::uint32_t> parent(count.size());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  for (std::size_t v = 0; v < cell.size(); ++v)
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) {
          const auto it = voxel_index.find(key(cell[v][0] + dx, cell[v][1] + dy, cell[v][2] + dz));
          if (it == voxel_index.end()) continue;
          const std::uint32_t a = find(static_cast<std::uint32_t>(v)), b = find(it->second);
          if (a != b) parent[a] = b;
        }
  std::unordered_map<std::uint32_t, std::size_t> sizes;
  for (std::size_t v = 0; v < cell.size(); ++v) sizes[find(static_cast<std::uint32_t>(v))] += count[v];
  return static_cast<std::size_t>(std::count_if(sizes.begin(), sizes.end(), [&](const auto& kv) { return kv.second >= min_points; }));
}

}  // namespace

FrameStats compute_frame_stats(const PointCloud& cloud, const std::vector<std::uint32_t>* labels, double intensity_scale) {
  FrameStats s;
  s.points = cloud.size();
  if (cloud.empty()) return s;
  if (labels) check_per_point_size(labels->size(), cloud.size(), "labels");

  const std::vector<std::uint16_t> ring = cloud.has_ring() ? cloud.ring : estimate_rings(cloud);
  std::vector<std::size_t> per_ring;
  for (std::uint16_t r : ring) {
    if (r >= per_ring.size()) per_ring.resize(r + 1u, 0);
    ++per_ring[r];
  }
  s.rings = per_ring.size();
  std::vector<std::size_t> sorted = per_ring;
  std::sort(sorted.begin(), sorted.end());
  s.ring_min = sorted.front();
  s.ring_max = sorted.back();
  s.ring_median = sorted[sorted.size() / 2];

  std::vector<double> ranges;
  ranges.reserve(cloud.size());
  double intensity = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.is_finite(i)) continue;
    ranges.push_back(std::sqrt(double(cloud.x[i]) * cloud.x[i] + double(cloud.y[i]) * cloud.y[i] + double(cloud.z[i]) * cloud.z[i]));
    intensity += cloud.intensity[i];
  }
  if (!ranges.empty()) {
    std::sort(ranges.begin(), ranges.end());
    s.range_median = ranges[ranges.size() / 2];
    s.range_p99 = ranges[std::min(ranges.size() - 1, ranges.size() * 99 / 100)];
    s.mean_intensity = intensity / static_cast<double>(ranges.size()) / intensity_scale;
  }

  std::vector<bool> non_ground(cloud.size(), true);
  if (labels) {
    std::size_t ground = 0, vehicle = 0, building = 0, vegetation = 0, person = 0;
    std::unordered_map<std::uint16_t, std::size_t> inst;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const std::uint16_t sem = data::semantic_of((*labels)[i]);
      const std::uint16_t id = data::instance_of((*labels)[i]);
      if (id) ++inst[id];
      if (semantic::is_ground(sem)) ++ground;
      if (semantic::is_ground(sem) || sem == semantic::unlabeled || sem == semantic::outlier) non_ground[i] = false;
      if ((sem >= 10 && sem <= 20) || sem == 252 || sem == 256 || sem == 257 || sem == 258 || sem == 259) ++vehicle;
      if (sem == semantic::building) ++building;
      if (sem == semantic::vegetation || sem == semantic::trunk) ++vegetation;
      if (sem == semantic::person || sem == semantic::bicyclist || sem == 32 || sem == 253 || sem == 254 || sem == 255)
        ++person;
    }
    const double n = static_cast<double>(cloud.size());
    s.ground_share = ground / n;
    s.share_vehicle = vehicle / n;
    s.share_building = building / n;
    s.share_vegetation = vegetation / n;
    s.share_person = person / n;
    s.instances = static_cast<std::size_t>(std::count_if(inst.begin(), inst.end(), [](const auto& kv) { return kv.second >= 20; }));
  }
  s.clusters = count_clusters(cloud, non_ground, 0.4, 20);
  return s;
}

}  // namespace psa::synth
