#include "psa/data/ring_sidecar.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include "input_file.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::data {

std::filesystem::path ring_sidecar_path(const std::filesystem::path& frame) {
  std::filesystem::path p = frame;
  p += ".ring.u16";
  return p;
}

std::vector<std::uint16_t> read_ring_sidecar(const std::filesystem::path& path, std::int64_t expected_points) {
  const std::string bytes = detail::read_input_file(path);
  const std::size_t n =
      detail::record_count(bytes.size(), sizeof(std::uint16_t), path, "one uint16 ring per point", "a .ring.u16 file");
  if (expected_points >= 0 && n != static_cast<std::size_t>(expected_points))
    throw Error("ring has " + std::to_string(n) + " entries, cloud has " + std::to_string(expected_points) + " points",
                {path.string(), ""});
  std::vector<std::uint16_t> rings(n);
  if (n) std::memcpy(rings.data(), bytes.data(), bytes.size());
  return rings;
}

void write_ring_sidecar(const std::filesystem::path& path, const std::vector<std::uint16_t>& rings) {
  write_file_atomic(path, rings.data(), rings.size() * sizeof(std::uint16_t));
}

std::size_t organised_columns(const PointCloud& cloud) {
  if (!cloud.has_ring() || cloud.empty() || cloud.ring.size() != cloud.size()) return 0;
  const std::size_t rows = static_cast<std::size_t>(*std::max_element(cloud.ring.begin(), cloud.ring.end())) + 1;
  // A single ring says nothing about layout, and a repair would change nothing.
  if (rows < 2 || cloud.size() % rows != 0) return 0;
  const std::size_t columns = cloud.size() / rows;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const bool no_return = cloud.x[i] == 0.0f && cloud.y[i] == 0.0f && cloud.z[i] == 0.0f;
    if (!no_return && cloud.ring[i] != i / columns) return 0;
  }
  return columns;
}

void rings_from_rows(PointCloud& cloud, std::size_t columns) {
  if (columns == 0 || cloud.size() % columns != 0)
    throw Error("cannot take rings from rows: " + std::to_string(cloud.size()) + " points are not a whole number of " +
                std::to_string(columns) + "-column rows");
  if (cloud.size() / columns > 0x10000)
    throw Error(std::to_string(cloud.size() / columns) + " rows do not fit a uint16 ring index");
  cloud.ring.resize(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) cloud.ring[i] = static_cast<std::uint16_t>(i / columns);
}

}  // namespace psa::data
