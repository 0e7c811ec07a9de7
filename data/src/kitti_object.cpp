#include "psa/data/kitti_object.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <system_error>

#include "input_file.hpp"
#include "text_fields.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::data {
namespace {

using detail::for_each_line;
using detail::split_fields;
using detail::to_number;

constexpr double kPi = 3.14159265358979323846;

void append_number(std::string& out, double value) {
  char buffer[64];
  const auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, ec == std::errc() ? ptr : buffer);
}

constexpr const char* kLabelFieldNames[16] = {"type", "truncated", "occluded", "alpha", "left", "top", "right", "bottom",
                                              "h", "w", "l", "x", "y", "z", "rotation_y", "score"};

KittiObject parse_label_line(const std::vector<std::string_view>& fields, const std::string& where, const std::string& source) {
  if (fields.size() != 15 && fields.size() != 16)
    throw Error(where + ": " + std::to_string(fields.size()) + " fields, expected 15 (type truncated occluded alpha left top right bottom h w l x y z "
                "rotation_y) or 16 (with a score)", {source, ""});
  double v[16] = {};
  for (std::size_t i = 1; i < fields.size(); ++i) {
    const auto number = to_number(fields[i]);
    if (!number) throw Error(where + ": field " + std::to_string(i + 1) + " (" + kLabelFieldNames[i] + ") '" + std::string(fields[i]) + "' is not a number", {source, ""});
    if (!std::isfinite(*number)) throw Error(where + ": field " + std::to_string(i + 1) + " (" + kLabelFieldNames[i] + ") is not finite", {source, ""});
    v[i] = *number;
  }
  KittiObject o;
  o.type = std::string(fields[0]);
  o.truncation = v[1];
  if (v[2] != std::floor(v[2]) || v[2] < -1 || v[2] > 3)
    throw Error(where + ": occluded is " + std::string(fields[2]) + ", expected an integer in -1..3", {source, ""});
  o.occlusion = static_cast<int>(v[2]);
  o.alpha = v[3];
  o.bbox = {v[4], v[5], v[6], v[7]};
  o.h = v[8];
  o.w = v[9];
  o.l = v[10];
  o.x = v[11];
  o.y = v[12];
  o.z = v[13];
  o.rotation_y = v[14];
  if (fields.size() == 16) o.score = v[15];
  const bool dont_care = o.type == "DontCare";
  for (int i = 8; i <= 10; ++i)
    if (v[i] < 0 && !(dont_care && v[i] == -1))
      throw Error(where + ": " + kLabelFieldNames[i] + " is " + std::string(fields[i]) + ", a size must be >= 0", {source, ""});
  return o;
}

Eigen::Matrix<double, 3, 4> matrix_3x4(const std::vector<double>& v) {
  Eigen::Matrix<double, 3, 4> m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[static_cast<std::size_t>(r * 4 + c)];
  return m;
}

void append_matrix(std::string& out, const char* key, const double* values, int count) {
  out += key;
  out += ':';
  for (int i = 0; i < count; ++i) {
    out += ' ';
    append_number(out, values[i]);
  }
  out += '\n';
}

}  // namespace

std::vector<KittiObject> parse_kitti_label(std::string_view text, const std::string& source) {
  std::vector<KittiObject> out;
  for_each_line(text, [&](std::string_view line, int number) {
    const auto fields = split_fields(line);
    if (fields.empty()) return;
    out.push_back(parse_label_line(fields, "line " + std::to_string(number), source));
  });
  return out;
}

std::vector<KittiObject> read_kitti_label(const std::filesystem::path& path) {
  return parse_kitti_label(detail::read_input_file(path), path.string());
}

std::string kitti_label_to_text(const std::vector<KittiObject>& objects) {
  std::string out;
  for (const KittiObject& o : objects) {
    out += o.type.empty() ? std::string("DontCare") : o.type;
    const double values[] = {o.truncation, static_cast<double>(o.occlusion), o.alpha, o.bbox[0], o.bbox[1], o.bbox[2], o.bbox[3],
                             o.h, o.w, o.l, o.x, o.y, o.z, o.rotation_y};
    for (const double v : values) {
      out += ' ';
      append_number(out, v);
    }
    if (o.score) {
      out += ' ';
      append_number(out, *o.score);
    }
    out += '\n';
  }
  return out;
}

void write_kitti_label(const std::filesystem::path& path, const std::vector<KittiObject>& objects) {
  write_file_atomic(path, kitti_label_to_text(objects));
}

Eigen::Vector3d KittiCalib::lidar_to_rect(const Eigen::Vector3d& p) const {
  return R0_rect * (Tr_velo_to_cam.leftCols<3>() * p + Tr_velo_to_cam.col(3));
}

Eigen::Vector3d KittiCalib::rect_to_lidar(const Eigen::Vector3d& p) const {
  // Solved, not transposed: calibrated rotations are orthonormal only to about 1e-6.
  const Eigen::Vector3d camera = R0_rect.partialPivLu().solve(p);
  return Tr_velo_to_cam.leftCols<3>().partialPivLu().solve(camera - Tr_velo_to_cam.col(3));
}

std::optional<Eigen::Vector2d> KittiCalib::project(const Eigen::Vector3d& rect, int camera) const {
  if (camera < 0 || camera > 3) throw UsageError("KITTI camera must be 0..3, got " + std::to_string(camera));
  const Eigen::Vector3d h = P[static_cast<std::size_t>(camera)].leftCols<3>() * rect + P[static_cast<std::size_t>(camera)].col(3);
  if (!(h.z() > 0)) return std::nullopt;
  return Eigen::Vector2d(h.x() / h.z(), h.y() / h.z());
}

KittiCalib parse_kitti_calib(std::string_view text, const std::string& source) {
  std::map<std::string, std::pair<std::vector<double>, int>> entries;  // key -> numbers, line
  for_each_line(text, [&](std::string_view line, int number) {
    const std::size_t colon = line.find(':');
    if (colon == std::string_view::npos) return;
    const auto key_fields = split_fields(line.substr(0, colon));
    if (key_fields.size() != 1) return;
    std::vector<double> values;
    bool numeric = true;
    for (const auto field : split_fields(line.substr(colon + 1))) {
      const auto v = to_number(field);
      if (!v || !std::isfinite(*v)) numeric = false;
      values.push_back(v.value_or(0));
    }
    entries[std::string(key_fields[0])] = {numeric ? values : std::vector<double>{}, numeric ? number : -number};
  });
  const auto get = [&](std::initializer_list<const char*> names, std::size_t count) {
    for (const char* name : names) {
      const auto it = entries.find(name);
      if (it == entries.end()) continue;
      const auto& [values, line] = it->second;
      if (line < 0) throw Error(std::string(name) + " (line " + std::to_string(-line) + ") holds a value that is not a finite number", {source, ""});
      if (values.size() != count)
        throw Error(std::string(name) + " (line " + std::to_string(line) + ") has " + std::to_string(values.size()) + " numbers, expected " +
                        std::to_string(count), {source, ""});
      return values;
    }
    std::string keys;
    for (const auto& [k, e] : entries) keys += (keys.empty() ? "" : ", ") + k;
    throw Error(std::string("no ") + *names.begin() + " in the calibration (keys: " + (keys.empty() ? "none" : keys) + ")", {source, ""});
  };
  KittiCalib c;
  const char* p_names[4] = {"P0", "P1", "P2", "P3"};
  for (int i = 0; i < 4; ++i) c.P[static_cast<std::size_t>(i)] = matrix_3x4(get({p_names[i]}, 12));
  const auto r0 = get({"R0_rect", "R_rect"}, 9);
  for (int r = 0; r < 3; ++r)
    for (int col = 0; col < 3; ++col) c.R0_rect(r, col) = r0[static_cast<std::size_t>(r * 3 + col)];
  c.Tr_velo_to_cam = matrix_3x4(get({"Tr_velo_to_cam", "Tr_velo_cam"}, 12));
  if (std::abs(c.R0_rect.determinant()) < 1e-9) throw Error("R0_rect is singular", {source, ""});
  if (std::abs(c.Tr_velo_to_cam.leftCols<3>().determinant()) < 1e-9) throw Error("the rotation of Tr_velo_to_cam is singular", {source, ""});
  return c;
}

KittiCalib read_kitti_calib(const std::filesystem::path& path) { return parse_kitti_calib(detail::read_input_file(path), path.string()); }

std::string kitti_calib_to_text(const KittiCalib& calib) {
  std::string out;
  const char* p_names[4] = {"P0", "P1", "P2", "P3"};
  double values[12];
  for (int i = 0; i < 4; ++i) {
    for (int k = 0; k < 12; ++k) values[k] = calib.P[static_cast<std::size_t>(i)](k / 4, k % 4);
    append_matrix(out, p_names[i], values, 12);
  }
  for (int k = 0; k < 9; ++k) values[k] = calib.R0_rect(k / 3, k % 3);
  append_matrix(out, "R0_rect", values, 9);
  for (int k = 0; k < 12; ++k) values[k] = calib.Tr_velo_to_cam(k / 4, k % 4);
  append_matrix(out, "Tr_velo_to_cam", values, 12);
  return out;
}

KittiObject box_to_kitti_object(const Box3D& box, const KittiCalib& calib, KittiObject base) {
  const Eigen::Vector3d bottom = calib.lidar_to_rect(Eigen::Vector3d(box.cx, box.cy, box.cz - 0.5 * box.h));
  base.x = bottom.x();
  base.y = bottom.y();
  base.z = bottom.z();
  base.h = box.h;
  base.w = box.w;
  base.l = box.l;
  base.rotation_y = wrap_angle(-box.yaw - 0.5 * kPi);
  return base;
}

Box3D kitti_object_to_box(const KittiObject& object, const KittiCalib& calib) {
  const Eigen::Vector3d bottom = calib.rect_to_lidar(Eigen::Vector3d(object.x, object.y, object.z));
  Box3D b;
  b.cx = bottom.x();
  b.cy = bottom.y();
  b.cz = bottom.z() + 0.5 * object.h;
  b.l = object.l;
  b.w = object.w;
  b.h = object.h;
  b.yaw = wrap_angle(-object.rotation_y - 0.5 * kPi);
  return b;
}

std::array<Eigen::Vector3d, 8> kitti_object_corners(const KittiObject& o) {
  const double c = std::cos(o.rotation_y), s = std::sin(o.rotation_y);
  const double xs[4] = {0.5 * o.l, 0.5 * o.l, -0.5 * o.l, -0.5 * o.l};
  const double zs[4] = {0.5 * o.w, -0.5 * o.w, -0.5 * o.w, 0.5 * o.w};
  std::array<Eigen::Vector3d, 8> out;
  for (int level = 0; level < 2; ++level)
    for (int k = 0; k < 4; ++k)  // rotation about the camera y axis: x' = c x + s z, z' = -s x + c z
      out[static_cast<std::size_t>(level * 4 + k)] = Eigen::Vector3d(o.x + c * xs[k] + s * zs[k], o.y - level * o.h, o.z - s * xs[k] + c * zs[k]);
  return out;
}

std::optional<std::array<double, 4>> project_to_image_extent(const KittiObject& object, const KittiCalib& calib, double near) {
  const auto corners = kitti_object_corners(object);
  // The box's part in front of the near plane: its corners there plus where its 12 edges cross the plane.
  std::vector<Eigen::Vector3d> kept;
  for (const auto& p : corners)
    if (p.z() >= near) kept.push_back(p);
  static constexpr int kEdges[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6}, {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (const auto& e : kEdges) {
    const Eigen::Vector3d& a = corners[static_cast<std::size_t>(e[0])];
    const Eigen::Vector3d& b = corners[static_cast<std::size_t>(e[1])];
    if ((a.z() < near) != (b.z() < near)) kept.push_back(a + (b - a) * ((near - a.z()) / (b.z() - a.z())));
  }
  double left = INFINITY, top = INFINITY, right = -INFINITY, bottom = -INFINITY;
  for (const auto& p : kept) {
    const auto uv = calib.project(p);
    if (!uv) continue;
    left = std::min(left, uv->x());
    right = std::max(right, uv->x());
    top = std::min(top, uv->y());
    bottom = std::max(bottom, uv->y());
  }
  if (!(left <= right)) return std::nullopt;
  return std::array<double, 4>{left, top, right, bottom};
}

std::optional<std::array<double, 4>> project_to_image_box(const KittiObject& object, const KittiCalib& calib, double width, double height,
                                                          double near) {
  if (!(width > 0) || !(height > 0)) throw UsageError("image size must be positive, got " + std::to_string(width) + " x " + std::to_string(height));
  auto box = project_to_image_extent(object, calib, near);
  if (!box) return std::nullopt;
  // Pixel centres run 0..width-1, as the devkit's and OpenPCDet's clipping.
  auto& [left, top, right, bottom] = *box;
  left = std::clamp(left, 0.0, width - 1);
  right = std::clamp(right, 0.0, width - 1);
  top = std::clamp(top, 0.0, height - 1);
  bottom = std::clamp(bottom, 0.0, height - 1);
  if (!(right > left) || !(bottom > top)) return std::nullopt;
  return box;
}

}  // namespace psa::data
