#pragma once
// Private to psa_data_pcl: PointCloud <-> pcl::PCLPointCloud2, the field-generic form both PCL readers produce.
#include <pcl/PCLPointCloud2.h>

#include <Eigen/Geometry>
#include <exception>
#include <filesystem>
#include <string>

#include "psa/common/error.hpp"
#include "psa/data/pcl_formats.hpp"

namespace psa::data::detail {

// Throws psa::Error naming `file` for a missing x/y/z field, an inconsistent layout or a bad ring/label value.
LabelledCloud from_cloud2(const pcl::PCLPointCloud2& cloud2, const std::filesystem::path& file);
pcl::PCLPointCloud2 to_cloud2(const PointCloud& cloud, const std::vector<std::uint32_t>* labels);

// Reads `file` with a PCL reader (pcl::PCDReader, pcl::PLYReader) and converts it; PCL's exceptions and error
// statuses become psa::Error naming the file. `kind` ("PCD", "PLY") goes into the messages.
template <class Reader>
LabelledCloud read_with_pcl(Reader reader, const std::filesystem::path& file, const std::string& kind) {
  pcl::PCLPointCloud2 cloud2;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0;
  int status = -1;
  try {
    status = reader.read(file.string(), cloud2, origin, orientation, version);
  } catch (const std::exception& e) {
    throw Error("PCL cannot read this " + kind + " file: " + e.what(), {file.string(), ""});
  }
  if (status < 0)
    throw Error("PCL cannot read this " + kind + " file (status " + std::to_string(status) + "): not a " + kind +
                    " file, truncated, or a bad header",
                {file.string(), ""});
  return from_cloud2(cloud2, file);
}

}  // namespace psa::data::detail
