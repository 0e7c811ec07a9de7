#pragma once
// Ring side files: `<frame>.bin.ring.u16` holds one little-endian uint16 ring index per point of a float32x4
// .bin, in the same order (the Ouster OS1-128 sample in ../shared/data/real ships one).
//
// Organised scans store pixels row-major, one row per ring, and keep no-return pixels as (0, 0, 0). Their side
// file may say ring 0 for those pixels; rings_from_rows() restores the ring from the row instead.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "psa/common/point_cloud.hpp"

namespace psa::data {

// "<frame>.ring.u16" beside the frame file.
std::filesystem::path ring_sidecar_path(const std::filesystem::path& frame);

// If expected_points is given, a count mismatch is an error carrying both numbers and the file name.
std::vector<std::uint16_t> read_ring_sidecar(const std::filesystem::path& path, std::int64_t expected_points = -1);
void write_ring_sidecar(const std::filesystem::path& path, const std::vector<std::uint16_t>& rings);

// Number of columns if `cloud` looks like an organised row-major scan: with R = max ring + 1 rows and
// C = size / R columns, every point that has a return (not exactly 0, 0, 0) carries ring i / C. Returns 0 when
// the cloud has no rings, has fewer than 2 rings, is not a whole number of rows, or a returning point disagrees.
std::size_t organised_columns(const PointCloud& cloud);

// Sets ring[i] = i / columns for every point. Throws psa::Error if the size is not a multiple of columns.
void rings_from_rows(PointCloud& cloud, std::size_t columns);

}  // namespace psa::data
