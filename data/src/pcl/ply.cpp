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
  pcl::PCLPointCloud2 cloud2;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0;
  int status = -1;
  try {
    status = pcl::PLYReader().read(path.string(), cloud2, origin, orientation, version);
  } catch (const std::exception& e) {
    throw Error(std::string("PCL cannot read this PLY file: ") + e.what(), {path.string(), ""});
  }
  if (status < 0)
    throw Error("PCL cannot read this PLY file (status " + std::to_string(status) +
                    "): not a PLY file, truncated, or a bad header",
                {path.string(), ""});
  return detail::from_cloud2(cloud2, path);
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
