#include "psa/augment/beam_render.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <unordered_map>

namespace psa::augment {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;
constexpr std::uint64_t kEmptyPixel = std::numeric_limits<std::uint64_t>::max();

// Row lookup for the centre sampling: a point belongs to the beam nearest in elevation (the same rule as
// SensorModel::ring_of), done on sin(elevation) = z / range so no asin is needed per point.
struct RingBoundaries {
  std::vector<double> sin_edge;  // H + 1 decreasing values: top limit, H - 1 midpoints, bottom limit
  std::vector<double> sin_beam, cos_beam;

  explicit RingBoundaries(const data::SensorModel& s) {
    const auto& el = s.elevations_deg;
    const std::size_t n = el.size();
    const double top_half = n > 1 ? (el[0] - el[1]) / 2 : 0.5;
    const double bottom_half = n > 1 ? (el[n - 2] - el[n - 1]) / 2 : 0.5;
    const auto clamp_sin = [](double deg) { return std::sin(std::clamp(deg, -90.0, 90.0) * kDegToRad); };
    sin_edge.push_back(clamp_sin(el[0] + top_half));
    for (std::size_t i = 0; i + 1 < n; ++i) sin_edge.push_back(clamp_sin((el[i] + el[i + 1]) / 2));
    sin_edge.push_back(clamp_sin(el[n - 1] - bottom_half));
    for (const double e : el) {
      sin_beam.push_back(std::sin(e * kDegToRad));
      cos_beam.push_back(std::cos(e * kDegToRad));
    }
  }
  // Ring for sin(elevation) = s, or -1 outside the top and bottom limits.
  int ring(double s) const {
    if (s > sin_edge.front() || s < sin_edge.back()) return -1;
    // First edge below s; the ring is the slot above it.
    const auto it = std::upper_bound(sin_edge.begin(), sin_edge.end(), s, [](double a, double b) { return a > b; });
    const int r = static_cast<int>(it - sin_edge.begin()) - 1;
    return std::clamp(r, 0, static_cast<int>(sin_beam.size()) - 1);
  }
};

// The same rule through a table: the sine range is cut into equal slots, each remembering the ring at its top,
// so a lookup is one multiply plus a short walk down (slots are much finer than beams); exact, as the walk
// compares against the true edges.
struct RingTable {
  const RingBoundaries& rings;
  std::vector<int> start;  // ring at the top of each slot
  double top, scale;
  static constexpr int kSlots = 4096;

  explicit RingTable(const RingBoundaries& r) : rings(r), start(kSlots + 1) {
    top = r.sin_edge.front();
    const double span = top - r.sin_edge.back();
    scale = span > 0 ? kSlots / span : 0;
    for (int k = 0; k <= kSlots; ++k) start[k] = r.ring(top - (span > 0 ? k / scale : 0));
  }
  int ring(double s) const {
    if (s > top || s < rings.sin_edge.back()) return -1;
    const int slot = std::min(static_cast<int>((top - s) * scale), kSlots);
    int r = std::max(start[slot], 0);
    const int last = static_cast<int>(rings.sin_beam.size()) - 1;
    while (r < last && s < rings.sin_edge[r + 1]) ++r;
    return r;
  }
};

// Column lookup without atan2: a polynomial azimuth (error about 2e-4 rad, a column is 3e-3 rad wide) picks a
// candidate, and exact side-of-line tests against the column edges correct it, so the result always equals
// SensorModel::column_of.
struct ColumnTable {
  std::vector<double> edge_cos, edge_sin;  // direction of the edge at 2*pi*c/W, c = 0..W
  int columns;
  double scale;

  explicit ColumnTable(int w) : edge_cos(w + 1), edge_sin(w + 1), columns(w), scale(w / (2.0 * kPi)) {
    for (int c = 0; c <= w; ++c) {
      edge_cos[c] = std::cos(2.0 * kPi * c / w);
      edge_sin[c] = std::sin(2.0 * kPi * c / w);
    }
  }
  static float fast_atan2(float y, float x) {
    const float ax = std::abs(x), ay = std::abs(y);
    const float mx = std::max(ax, ay), mn = std::min(ax, ay);
    const float a = mx > 0 ? mn / mx : 0.0f;
    const float s = a * a;
    float r = ((-0.0464964749f * s + 0.15931422f) * s - 0.327622764f) * s * a + a;
    if (ay > ax) r = 1.57079637f - r;
    if (x < 0) r = 3.14159274f - r;
    return y < 0 ? -r : r;
  }
  // Left of edge c (counter-clockwise from it) means the point's azimuth is at or past 2*pi*c/W.
  bool past_edge(int c, double x, double y) const { return edge_cos[c] * y - edge_sin[c] * x >= 0; }
  int column(float x, float y) const {
    float a = fast_atan2(y, x);
    if (a < 0) a += static_cast<float>(2.0 * kPi);
    int c = std::clamp(static_cast<int>(a * scale), 0, columns - 1);
    // Half-planes are only a valid test within half a turn of the edge; the candidate is a column or so off.
    while (c > 0 && !past_edge(c, x, y)) --c;
    while (c + 1 < columns && past_edge(c + 1, x, y)) ++c;
    return c;
  }
};

void check_inputs(const Scene& scene, const data::SensorModel& sensor, const RenderParams& params) {
  check_scene(scene, "render_beam_pattern");
  if (!std::isfinite(params.height_offset_m))
    throw UsageError("render_beam_pattern: height offset is not finite", scene.context);
  if (sensor.channels <= 0 || sensor.columns <= 0 ||
      sensor.elevations_deg.size() != static_cast<std::size_t>(sensor.channels))
    throw UsageError("render_beam_pattern: sensor '" + sensor.short_name + "' has " +
                         std::to_string(sensor.channels) + " channels, " +
                         std::to_string(sensor.elevations_deg.size()) + " elevations and " +
                         std::to_string(sensor.columns) + " columns",
                     scene.context);
  if (!(sensor.max_range_m > sensor.min_range_m) || sensor.min_range_m < 0)
    throw UsageError("render_beam_pattern: sensor '" + sensor.short_name + "' has range limits " +
                         std::to_string(sensor.min_range_m) + " .. " + std::to_string(sensor.max_range_m) + " m",
                     scene.context);
}

// The reference's projection (PSA-SSL LiDAR_augmentation.py) in one place, shared by points and box centres.
struct CornerGrid {
  double fov_up, fov_down, fov;
  int rows, columns;
  explicit CornerGrid(const data::SensorModel& s)
      : fov_up(s.fov_up_deg * kDegToRad), fov_down(s.fov_down_deg * kDegToRad),
        fov(std::abs(fov_up) + std::abs(fov_down)), rows(s.channels), columns(s.columns) {}
  // Truncation toward zero, as the reference: elevations just above fov_up land in row 0.
  long row(double elevation) const {
    return static_cast<long>(rows * (1.0 - (elevation - fov_down) / fov));
  }
  // u = W happens at atan2 = -pi; the reference spills it into the next row, we wrap it to column 0.
  int column(double azimuth) const {
    const long u = static_cast<long>(columns * 0.5 * (1.0 - azimuth / kPi));
    return u >= columns ? 0 : static_cast<int>(std::max(u, 0L));
  }
  double row_elevation(long row) const { return fov - (static_cast<double>(row) / rows) * fov - std::abs(fov_down); }
  double column_azimuth(int column) const { return kPi * (1.0 - 2.0 * column / columns); }
};

// Everything that maps a direction to a pixel and back for one sensor and one set of parameters.
struct Projection {
  const data::SensorModel& sensor;
  const RenderParams& params;
  int rows, columns;
  bool centre;      // PixelSampling::centre: beam elevations and column centres; else the reference's corner grid
  bool use_rings;   // rows from the source cloud's ring column
  RingBoundaries rings;
  CornerGrid grid;
  RingTable ring_table;
  ColumnTable column_table;
  float dz, min_range, max_range;  // height offset and range limits, m

  Projection(const Scene& scene, const data::SensorModel& s, const RenderParams& p)
      : sensor(s), params(p), rows(s.channels), columns(s.columns), centre(p.sampling == PixelSampling::centre),
        use_rings(p.rows_from_source_rings && scene.cloud.has_ring()), rings(s), grid(s), ring_table(rings),
        column_table(s.columns), dz(static_cast<float>(p.height_offset_m)), min_range(static_cast<float>(s.min_range_m)),
        max_range(static_cast<float>(s.max_range_m)) {}

  // The pixel of source point i, or false when it is out of range or outside the rows.
  bool pixel_of(const PointCloud& c, std::size_t i, float x, float y, float z, float d, std::size_t& pixel) const {
    if (!(d >= min_range && d < max_range)) return false;
    int row, column;
    if (use_rings) {
      row = c.ring[i];
      if (row >= rows) return false;
      column = column_table.column(x, y);
    } else if (centre) {
      row = ring_table.ring(static_cast<double>(z / d));
      if (row < 0) return false;
      column = column_table.column(x, y);
    } else {
      const long v = grid.row(std::asin(static_cast<double>(z / d)));
      if (v < 0 || v >= rows) return false;
      row = static_cast<int>(v);
      column = grid.column(std::atan2(y, x));
    }
    pixel = static_cast<std::size_t>(row) * columns + column;
    return true;
  }
};

// The nearest source point per pixel. A key holds the range bits in its high word (non-negative floats order like
// their bit patterns) and the source index in its low word, so one min() keeps the nearest point and breaks ties by
// the lower index.
std::vector<std::uint64_t> nearest_per_pixel(const Scene& scene, const Projection& projection) {
  std::vector<std::uint64_t> zbuffer(static_cast<std::size_t>(projection.rows) * static_cast<std::size_t>(projection.columns), kEmptyPixel);
  const auto& c = scene.cloud;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const float x = c.x[i], y = c.y[i], z = c.z[i] - projection.dz;
    const float d = std::sqrt(x * x + y * y + z * z);
    std::size_t pixel = 0;
    if (!projection.pixel_of(c, i, x, y, z, d, pixel)) continue;
    const std::uint64_t key = (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(d)) << 32) | i;
    if (key < zbuffer[pixel]) zbuffer[pixel] = key;
  }
  return zbuffer;
}

// One point per filled pixel, on the pixel's direction at the winner's range, in pixel order.
void emit_points(const std::vector<std::uint64_t>& zbuffer, const Projection& projection, Rendering& out) {
  const int rows = projection.rows, columns = projection.columns;
  std::vector<double> cos_az(columns), sin_az(columns), cos_el(rows), sin_el(rows);
  for (int col = 0; col < columns; ++col) {
    const double a = projection.centre ? projection.sensor.azimuth_rad(col) : projection.grid.column_azimuth(col);
    cos_az[col] = std::cos(a);
    sin_az[col] = std::sin(a);
  }
  for (int r = 0; r < rows; ++r) {
    const double e = projection.centre ? projection.sensor.elevation_rad(r) : projection.grid.row_elevation(r);
    cos_el[r] = std::cos(e);
    sin_el[r] = std::sin(e);
  }
  out.rows = rows;
  out.columns = columns;
  const std::size_t filled = static_cast<std::size_t>(
      std::count_if(zbuffer.begin(), zbuffer.end(), [](std::uint64_t k) { return k != kEmptyPixel; }));
  out.source.reserve(filled);
  out.x.reserve(filled);
  out.y.reserve(filled);
  out.z.reserve(filled);
  out.ring.reserve(filled);
  out.pixel.reserve(filled);
  for (std::size_t p = 0; p < zbuffer.size(); ++p) {
    const std::uint64_t key = zbuffer[p];
    if (key == kEmptyPixel) continue;
    const double d = std::bit_cast<float>(static_cast<std::uint32_t>(key >> 32));
    const int r = static_cast<int>(p / columns), col = static_cast<int>(p % columns);
    out.source.push_back(static_cast<std::uint32_t>(key & 0xffffffffu));
    out.x.push_back(static_cast<float>(d * cos_el[r] * cos_az[col]));
    out.y.push_back(static_cast<float>(d * cos_el[r] * sin_az[col]));
    out.z.push_back(static_cast<float>(d * sin_el[r]) + projection.dz);
    out.ring.push_back(static_cast<std::uint16_t>(r));
    out.pixel.push_back(static_cast<std::uint32_t>(p));
  }
}

// Per box, the summed displacement of its rendered points (3 values) and their count, for
// BoxCentreMode::follow_points.
struct PointShifts {
  std::vector<double> sum;
  std::vector<std::size_t> count;
};

PointShifts shifts_of_box_points(const Scene& scene, const Rendering& out) {
  PointShifts shifts{std::vector<double>(scene.boxes.size() * 3, 0.0), std::vector<std::size_t>(scene.boxes.size(), 0)};
  std::unordered_map<std::int32_t, std::size_t> box_of_cluster;
  for (std::size_t b = 0; b < scene.boxes.size(); ++b) box_of_cluster[scene.boxes[b].cluster] = b;
  const auto& c = scene.cloud;
  for (std::size_t k = 0; k < out.source.size(); ++k) {
    const auto src = out.source[k];
    if (scene.cluster[src] < 0) continue;
    const auto it = box_of_cluster.find(scene.cluster[src]);
    if (it == box_of_cluster.end()) continue;
    const std::size_t b = it->second;
    shifts.sum[3 * b] += out.x[k] - c.x[src];
    shifts.sum[3 * b + 1] += out.y[k] - c.y[src];
    shifts.sum[3 * b + 2] += out.z[k] - c.z[src];
    ++shifts.count[b];
  }
  return shifts;
}

// A box centre snapped to the pixel grid at its range, as the reference moves box centres (no FoV filter: outside
// the beams only the azimuth snaps).
void snap_centre(Box3D& b, const Projection& projection) {
  const double z = b.cz - projection.params.height_offset_m;
  const double horizontal = std::hypot(b.cx, b.cy), d = std::hypot(horizontal, z);
  if (!(d > 0)) return;
  const double azimuth = std::atan2(b.cy, b.cx);
  double el = std::atan2(z, horizontal), az = azimuth;
  if (projection.centre) {
    const int r = projection.rings.ring(z / d);
    if (r >= 0) el = projection.sensor.elevation_rad(r);
    az = projection.sensor.azimuth_rad(projection.sensor.column_of(azimuth));
  } else {
    el = projection.grid.row_elevation(projection.grid.row(el));
    az = projection.grid.column_azimuth(projection.grid.column(azimuth));
  }
  b.cx = d * std::cos(el) * std::cos(az);
  b.cy = d * std::cos(el) * std::sin(az);
  b.cz = d * std::sin(el) + projection.params.height_offset_m;
}

// The boxes of the rendering: kept, moved with their points' mean displacement, or snapped to the grid.
void move_boxes(const Scene& scene, const Projection& projection, Rendering& out) {
  const BoxCentreMode mode = projection.params.box_centres;
  PointShifts shifts;
  if (mode == BoxCentreMode::follow_points && !scene.boxes.empty()) shifts = shifts_of_box_points(scene, out);
  out.boxes.reserve(scene.boxes.size());
  for (std::size_t bi = 0; bi < scene.boxes.size(); ++bi) {
    Box3D b = scene.boxes[bi].box;
    if (mode == BoxCentreMode::keep) {
      out.boxes.push_back(b);
      continue;
    }
    if (!shifts.count.empty() && shifts.count[bi] > 0) {
      const double n = static_cast<double>(shifts.count[bi]);
      b.cx += shifts.sum[3 * bi] / n;
      b.cy += shifts.sum[3 * bi + 1] / n;
      b.cz += shifts.sum[3 * bi + 2] / n;
    } else {
      snap_centre(b, projection);
    }
    out.boxes.push_back(b);
  }
}

}  // namespace

Rendering render_beam_pattern(const Scene& scene, const data::SensorModel& sensor, const RenderParams& params) {
  check_inputs(scene, sensor, params);
  const Projection projection(scene, sensor, params);
  Rendering out;
  emit_points(nearest_per_pixel(scene, projection), projection, out);
  move_boxes(scene, projection, out);
  return out;
}

Scene to_scene(const Scene& source, const Rendering& rendering) {
  Scene out;
  out.context = source.context;
  const std::size_t n = rendering.source.size();
  out.cloud.x = rendering.x;
  out.cloud.y = rendering.y;
  out.cloud.z = rendering.z;
  out.cloud.ring = rendering.ring;
  out.cloud.intensity.resize(n);
  out.cluster.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    out.cloud.intensity[i] = source.cloud.intensity[rendering.source[i]];
    out.cluster[i] = source.cluster[rendering.source[i]];
  }
  out.boxes = source.boxes;
  for (std::size_t b = 0; b < out.boxes.size() && b < rendering.boxes.size(); ++b) out.boxes[b].box = rendering.boxes[b];
  return out;
}

}  // namespace psa::augment
