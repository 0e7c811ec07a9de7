#include "cloud2_conversion.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>

#include "psa/common/error.hpp"

namespace psa::data::detail {
namespace {

using Field = pcl::PCLPointField;

const Field* find_field(const pcl::PCLPointCloud2& c, const char* name) {
  for (const Field& f : c.fields)
    if (f.name == name) return &f;
  return nullptr;
}

std::size_t type_size(std::uint8_t datatype) {
  switch (datatype) {
    case Field::INT8:
    case Field::UINT8:
      return 1;
    case Field::INT16:
    case Field::UINT16:
      return 2;
    case Field::INT32:
    case Field::UINT32:
    case Field::FLOAT32:
      return 4;
    case Field::FLOAT64:
      return 8;
    default:
      return 0;
  }
}

template <class T>
double load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return static_cast<double>(v);
}

double read_value(const std::uint8_t* p, std::uint8_t datatype) {
  switch (datatype) {
    case Field::INT8:
      return load<std::int8_t>(p);
    case Field::UINT8:
      return load<std::uint8_t>(p);
    case Field::INT16:
      return load<std::int16_t>(p);
    case Field::UINT16:
      return load<std::uint16_t>(p);
    case Field::INT32:
      return load<std::int32_t>(p);
    case Field::UINT32:
      return load<std::uint32_t>(p);
    case Field::FLOAT32:
      return load<float>(p);
    default:
      return load<double>(p);
  }
}

// Reads one scalar field of every point; the first element when a field has count > 1.
class FieldReader {
 public:
  FieldReader(const pcl::PCLPointCloud2& c, const Field* f, const std::filesystem::path& file) : c_(c), f_(f) {
    if (!f_) return;
    const std::size_t size = type_size(f_->datatype);
    if (size == 0 || f_->count == 0)
      throw Error("field '" + f_->name + "' has an unsupported type " + std::to_string(f_->datatype) + " or count 0",
                  {file.string(), ""});
    if (static_cast<std::size_t>(f_->offset) + size > c_.point_step)
      throw Error("field '" + f_->name + "' at offset " + std::to_string(f_->offset) + " lies outside the " +
                      std::to_string(c_.point_step) + "-byte point",
                  {file.string(), ""});
  }
  explicit operator bool() const { return f_ != nullptr; }
  double operator()(std::size_t row, std::size_t column) const {
    return read_value(c_.data.data() + row * c_.row_step + column * c_.point_step + f_->offset, f_->datatype);
  }

 private:
  const pcl::PCLPointCloud2& c_;
  const Field* f_;
};

void add_field(pcl::PCLPointCloud2& c, const char* name, std::uint8_t datatype) {
  Field f;
  f.name = name;
  f.offset = c.point_step;
  f.datatype = datatype;
  f.count = 1;
  c.fields.push_back(f);
  c.point_step += static_cast<std::uint32_t>(type_size(datatype));
}

template <class T>
void store(std::uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

}  // namespace

LabelledCloud from_cloud2(const pcl::PCLPointCloud2& c, const std::filesystem::path& file) {
  const ErrorContext ctx{file.string(), ""};
  if (c.is_bigendian) throw Error("big-endian point data is not supported", ctx);
  const std::size_t rows = c.height, columns = c.width;
  if (rows * columns > 0) {
    if (c.row_step < columns * c.point_step || c.data.size() < rows * c.row_step)
      throw Error("point data holds " + std::to_string(c.data.size()) + " bytes, " + std::to_string(rows) + " x " +
                      std::to_string(columns) + " points of " + std::to_string(c.point_step) + " bytes need more",
                  ctx);
  }
  const FieldReader x(c, find_field(c, "x"), file), y(c, find_field(c, "y"), file), z(c, find_field(c, "z"), file);
  if (!x || !y || !z) throw Error("the file has no x, y, z fields", ctx);
  const FieldReader intensity(c, find_field(c, "intensity"), file);
  const FieldReader ring(c, find_field(c, "ring"), file);
  const Field* time_field = find_field(c, "time");
  const bool time_in_ns = time_field == nullptr && find_field(c, "t") != nullptr;
  const FieldReader time(c, time_field ? time_field : find_field(c, "t"), file);
  const FieldReader label(c, find_field(c, "label"), file);

  LabelledCloud out;
  PointCloud& p = out.cloud;
  const std::size_t n = rows * columns;
  if (ring) p.ring.resize(n);
  if (time) p.time.resize(n);
  p.resize(n);
  if (label) out.labels.emplace(n);
  std::size_t i = 0;
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t col = 0; col < columns; ++col, ++i) {
      p.x[i] = static_cast<float>(x(r, col));
      p.y[i] = static_cast<float>(y(r, col));
      p.z[i] = static_cast<float>(z(r, col));
      p.intensity[i] = intensity ? static_cast<float>(intensity(r, col)) : 0.0f;
      if (ring) {
        const double v = ring(r, col);
        if (!(v >= 0 && v <= std::numeric_limits<std::uint16_t>::max()) || v != std::floor(v)) {
          std::ostringstream msg;
          msg << "point " << i << " has ring value " << v << "; expected an integer in 0..65535";
          throw Error(msg.str(), ctx);
        }
        p.ring[i] = static_cast<std::uint16_t>(v);
      }
      if (time) p.time[i] = static_cast<float>(time_in_ns ? time(r, col) * 1e-9 : time(r, col));
      if (label) {
        const double v = label(r, col);
        if (!(v >= 0 && v <= std::numeric_limits<std::uint32_t>::max()) || v != std::floor(v)) {
          std::ostringstream msg;
          msg << "point " << i << " has label value " << v << "; expected an integer in 0..4294967295";
          throw Error(msg.str(), ctx);
        }
        (*out.labels)[i] = static_cast<std::uint32_t>(v);
      }
    }
  }
  return out;
}

pcl::PCLPointCloud2 to_cloud2(const PointCloud& cloud, const std::vector<std::uint32_t>* labels) {
  cloud.check_consistent();
  if (labels) check_per_point_size(labels->size(), cloud.size(), "labels");
  pcl::PCLPointCloud2 c;
  add_field(c, "x", Field::FLOAT32);
  add_field(c, "y", Field::FLOAT32);
  add_field(c, "z", Field::FLOAT32);
  add_field(c, "intensity", Field::FLOAT32);
  if (cloud.has_ring()) add_field(c, "ring", Field::UINT16);
  if (cloud.has_time()) add_field(c, "time", Field::FLOAT32);
  if (labels) add_field(c, "label", Field::UINT32);
  c.height = 1;
  c.width = static_cast<std::uint32_t>(cloud.size());
  c.row_step = c.point_step * c.width;
  c.is_bigendian = false;
  c.is_dense = cloud.count_nonfinite() == 0;
  c.data.resize(static_cast<std::size_t>(c.row_step));
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    std::uint8_t* p = c.data.data() + i * c.point_step;
    std::size_t f = 0;
    store(p + c.fields[f++].offset, cloud.x[i]);
    store(p + c.fields[f++].offset, cloud.y[i]);
    store(p + c.fields[f++].offset, cloud.z[i]);
    store(p + c.fields[f++].offset, cloud.intensity[i]);
    if (cloud.has_ring()) store(p + c.fields[f++].offset, cloud.ring[i]);
    if (cloud.has_time()) store(p + c.fields[f++].offset, cloud.time[i]);
    if (labels) store(p + c.fields[f++].offset, (*labels)[i]);
  }
  return c;
}

}  // namespace psa::data::detail
