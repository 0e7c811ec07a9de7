// Plugs the PCL readers into read_frame(). psa_data_pcl's link interface names the extern "C" symbol below with
// --undefined, so this object file is linked (and its static registrar runs) in every program that links the
// library, even one that never calls into it directly.
#include "psa/data/frame_reader_registry.hpp"
#include "psa/data/pcl_formats.hpp"

namespace psa::data {
namespace {

Frame frame_from(LabelledCloud&& lc) {
  Frame f;
  f.cloud = std::move(lc.cloud);
  if (lc.labels) f.labels = PointLabels::from_packed(*lc.labels);
  return f;
}

const bool kRegistered = (enable_pcl_formats(), true);

}  // namespace

void enable_pcl_formats() {
  register_frame_reader(FrameFormat::pcd, [](const FrameRef& ref) { return frame_from(read_pcd(ref.points)); });
  register_frame_reader(FrameFormat::ply, [](const FrameRef& ref) { return frame_from(read_ply(ref.points)); });
}

}  // namespace psa::data

extern "C" int psa_data_pcl_register_formats() { return psa::data::kRegistered ? 1 : 0; }
