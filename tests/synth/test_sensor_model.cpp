#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <numbers>

#include "psa/common/error.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/sensor_model.hpp"
#include "psa/synth/frame_stats.hpp"
#include "test_support.hpp"

using psa::data::parse_sensor_table;
using psa::data::sensor_by_name;

namespace {
constexpr double kDeg = std::numbers::pi / 180.0;

std::string minimal(const std::string& extra = "", const std::string& name = "test") {
  return "sensors:\n  - name: " + name + "\n    short: t" + name +
         "\n    channels: 4\n    fov_up_deg: 3\n    fov_down_deg: -3\n    columns: 360\n"
         "    min_range_m: 1\n    max_range_m: 50\n    height_m: 1.5\n" + extra;
}

void expect_error(const std::string& yaml, const std::string& fragment) {
  try {
    parse_sensor_table(yaml, "test.yaml");
    FAIL() << "expected an error mentioning '" << fragment << "'";
  } catch (const psa::Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_EQ(e.context().file, "test.yaml");
  }
}
}  // namespace

TEST(SensorModel, ShippedTableHasThePapersSensors) {
  struct Expect {
    const char* name;
    int channels, columns;
    double up, down, height;
  };
  for (const Expect& e : {Expect{"v32", 32, 2048, 10.67, -30.67, 1.73}, Expect{"v64", 64, 2048, 2.0, -24.9, 1.73},
                          Expect{"o64", 64, 1024, 22.5, -22.5, 1.73}, Expect{"nusc32", 32, 1084, 10.67, -30.67, 1.84},
                          Expect{"o128", 128, 1024, 22.5, -22.5, 1.73}}) {
    const auto& s = sensor_by_name(e.name);
    EXPECT_EQ(s.channels, e.channels) << e.name;
    EXPECT_EQ(s.columns, e.columns) << e.name;
    EXPECT_DOUBLE_EQ(s.fov_up_deg, e.up) << e.name;
    EXPECT_DOUBLE_EQ(s.fov_down_deg, e.down) << e.name;
    EXPECT_DOUBLE_EQ(s.height_m, e.height) << e.name;
    ASSERT_EQ(static_cast<int>(s.elevations_deg.size()), e.channels);
    for (std::size_t i = 1; i < s.elevations_deg.size(); ++i) EXPECT_LT(s.elevations_deg[i], s.elevations_deg[i - 1]);
    EXPECT_GT(s.range_noise_m, 0);
    EXPECT_GT(s.max_range_m, s.min_range_m);
  }
  EXPECT_EQ(psa::data::sensor_table().size(), 5u);
}

TEST(SensorModel, UniformSensorsSpanTheirFieldOfView) {
  const auto& o = sensor_by_name("o64");
  EXPECT_DOUBLE_EQ(o.elevations_deg.front(), 22.5);
  EXPECT_NEAR(o.elevations_deg.back(), -22.5, 1e-12);
  EXPECT_NEAR(o.elevations_deg[1] - o.elevations_deg[0], -45.0 / 63, 1e-12);
}

TEST(SensorModel, Hdl64TableIsNonUniform) {
  const auto& v = sensor_by_name("velodyne-hdl64e");
  EXPECT_EQ(v.short_name, "v64");
  // The upper block is packed tighter than the lower block.
  const double upper = (v.elevations_deg[0] - v.elevations_deg[31]) / 31;
  const double lower = (v.elevations_deg[32] - v.elevations_deg[63]) / 31;
  EXPECT_LT(upper, 0.38);
  EXPECT_GT(lower, 0.47);
  EXPECT_FALSE(v.self_occlusion.empty());
}

TEST(SensorModel, LookupAcceptsShortLongAliasAndCase) {
  EXPECT_EQ(&sensor_by_name("v64"), &sensor_by_name("VELODYNE-HDL64E"));
  EXPECT_EQ(&sensor_by_name("kitti"), &sensor_by_name("v64"));
  EXPECT_EQ(sensor_by_name("os1-128").short_name, "o128");
  EXPECT_EQ(sensor_by_name("nuscenes").short_name, "nusc32");
}

TEST(SensorModel, UnknownNameListsKnownSensors) {
  try {
    sensor_by_name("hdl-16");
    FAIL();
  } catch (const psa::UsageError& e) {
    const std::string m = e.what();
    for (const char* n : {"hdl-16", "v32", "v64", "o64", "nusc32", "o128"}) EXPECT_NE(m.find(n), std::string::npos) << m;
  }
}

TEST(SensorModel, RingAndColumnMappingsInvertEachOther) {
  for (const auto& s : psa::data::sensor_table()) {
    for (int r = 0; r < s.channels; ++r) ASSERT_EQ(s.ring_of(s.elevation_rad(r)), r) << s.name;
    for (int c = 0; c < s.columns; ++c) ASSERT_EQ(s.column_of(s.azimuth_rad(c)), c) << s.name;
    EXPECT_EQ(s.ring_of(s.elevation_rad(0) + 3 * kDeg), -1);
    EXPECT_EQ(s.ring_of(s.elevation_rad(s.channels - 1) - 3 * kDeg), -1);
    EXPECT_EQ(s.column_of(-1e-9), s.columns - 1);
    EXPECT_EQ(s.column_of(4 * std::numbers::pi + 1e-9), 0);
    EXPECT_EQ(s.rays(), static_cast<std::size_t>(s.channels) * static_cast<std::size_t>(s.columns));
  }
  const auto& v = sensor_by_name("v64");
  EXPECT_GT(v.azimuth_rad(0), 0);  // rings start just left of +x, as KITTI scans
  EXPECT_LT(v.azimuth_rad(v.columns - 1), 0);
}

TEST(SensorModel, SelfOcclusionHidesLowBeamsBehindTheCar) {
  const auto& v = sensor_by_name("v64");
  EXPECT_TRUE(v.self_occluded(63, std::numbers::pi));
  EXPECT_TRUE(v.self_occluded(63, 0.0));
  EXPECT_FALSE(v.self_occluded(63, std::numbers::pi / 2));
  EXPECT_FALSE(v.self_occluded(0, std::numbers::pi));
  EXPECT_FALSE(sensor_by_name("o64").self_occluded(63, std::numbers::pi));
}

TEST(SensorModel, ParsesAMinimalTableWithDefaults) {
  const auto t = parse_sensor_table(minimal(), "x");
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].elevations_deg, (std::vector<double>{3, 1, -1, -3}));
  EXPECT_DOUBLE_EQ(t[0].frame_rate_hz, 10);
  EXPECT_DOUBLE_EQ(t[0].intensity.scale, 1.0);
  const auto t2 = parse_sensor_table(minimal("    intensity: {scale: 255, noise: 0.1}\n    elevations_deg: [2, 1, 0, -4]\n"), "x");
  EXPECT_DOUBLE_EQ(t2[0].intensity.scale, 255);
  EXPECT_DOUBLE_EQ(t2[0].elevations_deg[3], -4);
}

TEST(SensorModel, InvalidTablesNameTheProblem) {
  expect_error("sensors: [", "invalid YAML");
  expect_error("foo: 1\n", "'sensors:' list");
  expect_error("sensors: []\n", "no sensors");
  expect_error(minimal().substr(0, minimal().find("    height_m")), "missing key 'height_m'");
  expect_error(minimal("    elevations_deg: [1, 0, -1]\n"), "elevations_deg has 3 entries, channels is 4");
  expect_error(minimal("    elevations_deg: [1, 0, 0, -1]\n"), "must decrease strictly");
  expect_error(minimal("    elevations_deg: [20, 0, -1, -2]\n"), "far outside the field of view");
  expect_error(minimal("    dropout: 1.5\n"), "dropout must be in [0, 1)");
  expect_error(minimal("    colour: red\n"), "unknown key 'colour'");
  expect_error(minimal("    intensity: {gain: 2}\n"), "intensity.gain");
  expect_error(minimal("    self_occlusion: [{azimuth_deg: [10], below_deg: -5}]\n"), "needs [from, to]");
  expect_error(minimal("    channels_x: 1\n"), "unknown key");
  std::string bad_range = minimal();
  bad_range.replace(bad_range.find("max_range_m: 50"), 15, "max_range_m: 0.5");
  expect_error(bad_range, "must exceed min_range_m");
  std::string two = minimal() + minimal().substr(std::string("sensors:\n").size());
  expect_error(two, "is used by both");
}

TEST(SensorModel, Hdl64ElevationsMatchTheRealKittiFrame) {
  PSA_REQUIRE_REAL_FRAME(bin, "semkitti_00_000001.bin");
  const psa::PointCloud c = psa::data::read_kitti_bin(bin);
  const auto rings = psa::synth::estimate_rings(c);
  std::map<int, std::vector<double>> el;
  for (std::size_t i = 0; i < c.size(); ++i) el[rings[i]].push_back(std::atan2(c.z[i], std::hypot(c.x[i], c.y[i])) / kDeg);
  const auto& v = sensor_by_name("v64");
  ASSERT_EQ(el.size(), 64u);
  for (auto& [r, e] : el) {
    std::nth_element(e.begin(), e.begin() + static_cast<long>(e.size() / 2), e.end());
    EXPECT_NEAR(e[e.size() / 2], v.elevations_deg[static_cast<std::size_t>(r)], 0.06) << "ring " << r;
  }
}
