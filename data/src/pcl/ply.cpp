// PLY frames through pcl::PLYReader / PLYWriter.
#include <pcl/io/ply_io.h>

#include "cloud2_conversion.hpp"
#include "header_checks.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/data/pcl_formats.hpp"

namespace psa::data {

LabelledCloud read_ply(const std::filesystem::path& path) {
  detail::check_ply_header(path);
  return detail::read_with_pcl(pcl::PLYReader(), path, "PLY");
}

void write_ply(const std::filesystem::path& path, const PointCloud& cloud, const std::vector<std::uint32_t>* labels) {
  const pcl::PCLPointCloud2 cloud2 = detail::to_cloud2(cloud, labels);
  // PCL renders the header; the body is the packed vertex data. PLYWriter::writeBinary itself is not used: it
  // refuses empty clouds, drops NaN points of unorganised clouds (breaking index alignment with label files)
  // and does not write atomically.
  const std::string header = pcl::PLYWriter().generateHeaderBinary(
      cloud2, Eigen::Vector4f::Zero(), Eigen::Quaternionf::Identity(), static_cast<int>(cloud.size()), false);
  AtomicFile out(path);
  out.write(header);
  out.write(cloud2.data.data(), cloud2.data.size());
  out.commit();
}

}  // namespace psa::data
