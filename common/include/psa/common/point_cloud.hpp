#pragma once
// A LiDAR frame as a structure of arrays. Algorithms return indices into it rather than copies.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace psa {

struct PointCloud {
  std::vector<float> x, y, z;       // metres, sensor frame
  std::vector<float> intensity;     // sensor units (KITTI 0-1, nuScenes/Ouster 0-255)
  std::vector<std::uint16_t> ring;  // laser/ring index; empty when the format has none
  std::vector<float> time;          // seconds relative to the sweep start; empty when unknown

  std::size_t size() const { return x.size(); }
  bool empty() const { return x.empty(); }
  bool has_ring() const { return !ring.empty(); }
  bool has_time() const { return !time.empty(); }

  void reserve(std::size_t n);
  void resize(std::size_t n);  // resizes optional channels only if they are in use
  void clear();
  void push_back(float px, float py, float pz, float pi);

  // Number of points whose x, y, z or intensity is NaN or infinite.
  std::size_t count_nonfinite() const;
  bool is_finite(std::size_t i) const;

  // Throws psa::Error naming the channel if the arrays disagree in length.
  void check_consistent() const;
};

// Checks that a per-point array matches the cloud; the message carries both numbers.
void check_per_point_size(std::size_t entries, std::size_t points, const std::string& what);

}  // namespace psa
