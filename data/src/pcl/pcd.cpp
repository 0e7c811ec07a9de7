// PCD frames through pcl::PCDReader / PCDWriter.
#include <pcl/io/pcd_io.h>

#include "cloud2_conversion.hpp"
#include "header_checks.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/data/pcl_formats.hpp"

namespace psa::data {

LabelledCloud read_pcd(const std::filesystem::path& path) {
  detail::check_pcd_header(path);
  return detail::read_with_pcl(pcl::PCDReader(), path, "PCD");
}

void write_pcd(const std::filesystem::path& path, const PointCloud& cloud, const std::vector<std::uint32_t>* labels) {
  const pcl::PCLPointCloud2 cloud2 = detail::to_cloud2(cloud, labels);
  // PCL renders the header; the binary body is the packed point data itself, so it goes through AtomicFile
  // instead of PCL's own (non-atomic) file writer.
  const std::string header =
      pcl::PCDWriter().generateHeaderBinary(cloud2, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity());
  AtomicFile out(path);
  out.write(header);
  out.write("DATA binary\n");  // PCL's writer adds this line itself after the generated header
  out.write(cloud2.data.data(), cloud2.data.size());
  out.commit();
}

}  // namespace psa::data
