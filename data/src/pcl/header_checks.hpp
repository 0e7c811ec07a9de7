#pragma once
// Private to psa_data_pcl: header checks run before PCL sees a file. PCL 1.13 crashes on some malformed input
// (an empty or header-less .pcd segfaults PCDReader::read) and allocates whatever a header claims (a PLY that
// declares 10^12 vertices throws bad_alloc, 10^9 would exhaust memory), so the header is validated against the
// file size first. Both throw psa::Error naming the file and the problem.
#include <filesystem>

namespace psa::data::detail {

void check_pcd_header(const std::filesystem::path& path);
void check_ply_header(const std::filesystem::path& path);

}  // namespace psa::data::detail
