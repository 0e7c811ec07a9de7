#include "psa/data/waymo.hpp"

#include "psa/common/error.hpp"
#include "psa/data/npy.hpp"

namespace psa::data {
namespace {
constexpr std::size_t kColumns = 6;
}  // namespace

WaymoPoints read_waymo_npy(const std::filesystem::path& path) {
  const NpyArray a = read_npy(path);
  if (a.shape.size() != 2 || a.shape[1] != kColumns)
    throw Error("expected a Waymo point array of shape (N, 6) = x, y, z, intensity, elongation, NLZ; found shape " +
                    shape_text(a.shape) + " of '" + a.dtype.descr() + "'",
                {path.string(), ""});
  if (a.dtype.kind == NpyKind::boolean)
    throw Error("expected float32 point columns, found dtype '" + a.dtype.descr() + "'", {path.string(), ""});
  const std::vector<float> v = npy_to_float32(a);
  const std::size_t n = a.shape[0];
  WaymoPoints w;
  w.cloud.resize(n);
  w.elongation.resize(n);
  w.nlz_flag.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float* row = v.data() + i * kColumns;
    w.cloud.x[i] = row[0];
    w.cloud.y[i] = row[1];
    w.cloud.z[i] = row[2];
    w.cloud.intensity[i] = row[3];
    w.elongation[i] = row[4];
    w.nlz_flag[i] = row[5];
  }
  return w;
}

void write_waymo_npy(const std::filesystem::path& path, const WaymoPoints& points) {
  const PointCloud& c = points.cloud;
  c.check_consistent();
  if (!points.elongation.empty()) check_per_point_size(points.elongation.size(), c.size(), "elongation");
  if (!points.nlz_flag.empty()) check_per_point_size(points.nlz_flag.size(), c.size(), "nlz_flag");
  std::vector<float> v(c.size() * kColumns);
  for (std::size_t i = 0; i < c.size(); ++i) {
    float* row = v.data() + i * kColumns;
    row[0] = c.x[i];
    row[1] = c.y[i];
    row[2] = c.z[i];
    row[3] = c.intensity[i];
    row[4] = points.elongation.empty() ? 0.0f : points.elongation[i];
    row[5] = points.nlz_flag.empty() ? -1.0f : points.nlz_flag[i];
  }
  write_npy(path, make_npy(v, {c.size(), kColumns}));
}

std::vector<std::uint16_t> read_waymo_labels(const std::filesystem::path& path, std::int64_t expected_points) {
  const NpyArray a = read_npy(path);
  if (!(a.shape.size() == 1 || (a.shape.size() == 2 && a.shape[1] == 1)))
    throw Error("expected per-point labels of shape (N,) or (N, 1); found shape " + shape_text(a.shape),
                {path.string(), ""});
  const std::vector<std::int64_t> raw = npy_to_int64(a, path.string());
  if (expected_points >= 0 && raw.size() != static_cast<std::size_t>(expected_points))
    throw Error("labels has " + std::to_string(raw.size()) + " entries, cloud has " + std::to_string(expected_points) +
                    " points",
                {path.string(), ""});
  std::vector<std::uint16_t> labels(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) {
    if (raw[i] < 0 || raw[i] > 0xFFFF)
      throw Error("label " + std::to_string(raw[i]) + " of point " + std::to_string(i) + " is outside 0..65535",
                  {path.string(), ""});
    labels[i] = static_cast<std::uint16_t>(raw[i]);
  }
  return labels;
}

}  // namespace psa::data
