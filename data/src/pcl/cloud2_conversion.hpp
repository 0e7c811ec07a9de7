#pragma once
// Private to psa_data_pcl: PointCloud <-> pcl::PCLPointCloud2, the field-generic form both PCL readers produce.
#include <pcl/PCLPointCloud2.h>

#include <filesystem>

#include "psa/data/pcl_formats.hpp"

namespace psa::data::detail {

// Throws psa::Error naming `file` for a missing x/y/z field, an inconsistent layout or a bad ring/label value.
LabelledCloud from_cloud2(const pcl::PCLPointCloud2& cloud2, const std::filesystem::path& file);
pcl::PCLPointCloud2 to_cloud2(const PointCloud& cloud, const std::vector<std::uint32_t>* labels);

}  // namespace psa::data::detail
