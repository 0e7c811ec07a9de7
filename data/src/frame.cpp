#include "psa/data/frame.hpp"

#include <sstream>

#include "psa/common/error.hpp"
#include "psa/data/frame_reader_registry.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/nuscenes.hpp"
#include "psa/data/ring_sidecar.hpp"
#include "psa/data/waymo.hpp"

namespace psa::data {
namespace {

// The label file's own format follows from its extension, not from the points format: a list may pair a
// PCD export with a SemanticKITTI .label, for example.
PointLabels read_label_file(const std::filesystem::path& path, std::size_t points) {
  const auto expected = static_cast<std::int64_t>(points);
  const std::string ext = path.extension().string();
  if (ext == ".label") return PointLabels::from_packed(read_semantickitti_labels(path, expected));
  if (ext == ".npy") return PointLabels::from_semantic(read_waymo_labels(path, expected));
  const std::vector<std::uint8_t> raw = read_nuscenes_lidarseg(path, expected);
  return PointLabels::from_semantic(std::vector<std::uint16_t>(raw.begin(), raw.end()));
}

Frame read_with_plugin(const FrameRef& ref, FrameFormat format) {
  const FrameFileReader reader = registered_frame_reader(format);
  if (!reader)
    throw Error(std::string(format_name(format)) +
                    " files need PCL support, which is not linked into this program (link psa_data_pcl)",
                {ref.points.string(), ""});
  return reader(ref);
}

void reject_nonfinite(const Frame& f, const FrameRef& ref) {
  const PointCloud& c = f.cloud;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (c.is_finite(i)) continue;
    std::ostringstream msg;
    msg << f.nonfinite_points << " of " << c.size() << " points have NaN/Inf values (first: point " << i << " = "
        << c.x[i] << ", " << c.y[i] << ", " << c.z[i] << ", intensity " << c.intensity[i] << ")";
    throw Error(msg.str(), {ref.points.string(), ""});
  }
}

}  // namespace

PointLabels PointLabels::from_packed(const std::vector<std::uint32_t>& packed) {
  PointLabels l;
  l.has_instances = true;
  l.semantic.resize(packed.size());
  l.instance.resize(packed.size());
  for (std::size_t i = 0; i < packed.size(); ++i) {
    l.semantic[i] = semantic_of(packed[i]);
    l.instance[i] = instance_of(packed[i]);
  }
  return l;
}

PointLabels PointLabels::from_semantic(std::vector<std::uint16_t> semantic) {
  PointLabels l;
  l.instance.assign(semantic.size(), 0);
  l.semantic = std::move(semantic);
  return l;
}

FrameFormat resolve_frame_format(const FrameRef& ref) {
  if (ref.format != FrameFormat::automatic) return ref.format;
  const FrameFormat implied = format_from_file_name(ref.points);
  if (implied == FrameFormat::automatic)
    throw Error(
        "cannot tell the format from the file name; expected *.bin, *.pcd.bin, *.npy, *.pcd or *.ply, "
        "or name the format (" +
            frame_format_choices() + ")",
        {ref.points.string(), ref.id});
  if (implied == FrameFormat::kitti && !ref.labels.empty()) return FrameFormat::semantickitti;
  return implied;
}

Frame read_frame(const FrameRef& ref, const ReadFrameParams& params) {
  try {
    const FrameFormat format = resolve_frame_format(ref);
    Frame f;
    switch (format) {
      case FrameFormat::semantickitti:
      case FrameFormat::kitti:
        f.cloud = read_kitti_bin(ref.points);
        break;
      case FrameFormat::nuscenes:
        f.cloud = read_nuscenes_pcd_bin(ref.points);
        break;
      case FrameFormat::waymo:
        f.cloud = read_waymo_npy(ref.points).cloud;
        break;
      case FrameFormat::pcd:
      case FrameFormat::ply:
      case FrameFormat::automatic:
        f = read_with_plugin(ref, format);
        break;
    }
    f.id = ref.id;
    f.format = format;
    if (!ref.rings.empty()) {
      f.cloud.ring = read_ring_sidecar(ref.rings, static_cast<std::int64_t>(f.cloud.size()));
      if (params.rings_from_rows) {
        if (const std::size_t columns = organised_columns(f.cloud)) rings_from_rows(f.cloud, columns);
      }
    }
    if (!ref.labels.empty()) f.labels = read_label_file(ref.labels, f.cloud.size());
    if (f.labels) {
      check_per_point_size(f.labels->semantic.size(), f.cloud.size(), "labels");
      check_per_point_size(f.labels->instance.size(), f.cloud.size(), "instance labels");
    }
    f.cloud.check_consistent();
    f.nonfinite_points = f.cloud.count_nonfinite();
    if (f.nonfinite_points > 0 && params.nonfinite == NonFinitePolicy::reject) reject_nonfinite(f, ref);
    return f;
  } catch (const Error& e) {
    throw e.with_context({ref.points.string(), ref.id});
  }
}

}  // namespace psa::data
