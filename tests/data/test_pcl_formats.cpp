#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "data_test_helpers.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/pcl_formats.hpp"
#include "test_support.hpp"

namespace {
using psa::test::TempDir;

psa::PointCloud cloud_with_ring_and_time(std::size_t n) {
  psa::PointCloud c = psa::test::numbered_cloud(n);
  for (std::size_t i = 0; i < n; ++i) {
    c.ring.push_back(static_cast<std::uint16_t>(i % 128));
    c.time.push_back(0.001f * static_cast<float>(i));
  }
  return c;
}

using Writer = void (*)(const std::filesystem::path&, const psa::PointCloud&, const std::vector<std::uint32_t>*);
using Reader = psa::data::LabelledCloud (*)(const std::filesystem::path&);

struct Format {
  const char* ext;
  Writer write;
  Reader read;
};
const Format kFormats[] = {{".pcd", &psa::data::write_pcd, &psa::data::read_pcd},
                           {".ply", &psa::data::write_ply, &psa::data::read_ply}};

TEST(PclFormats, RoundTripEveryChannelAndLabels) {
  TempDir tmp;
  const psa::PointCloud c = cloud_with_ring_and_time(300);
  std::vector<std::uint32_t> labels;
  for (std::size_t i = 0; i < c.size(); ++i) labels.push_back(psa::data::make_label(static_cast<std::uint16_t>(i), 3));
  for (const Format& f : kFormats) {
    const auto path = tmp / (std::string("a") + f.ext);
    f.write(path, c, &labels);
    const psa::data::LabelledCloud r = f.read(path);
    psa::test::expect_same_points(c, r.cloud);
    EXPECT_EQ(r.cloud.ring, c.ring) << f.ext;
    EXPECT_EQ(r.cloud.time, c.time) << f.ext;
    ASSERT_TRUE(r.labels.has_value()) << f.ext;
    EXPECT_EQ(*r.labels, labels) << f.ext;
  }
}

TEST(PclFormats, PlainCloudHasNoOptionalChannels) {
  TempDir tmp;
  for (const Format& f : kFormats) {
    const auto path = tmp / (std::string("p") + f.ext);
    f.write(path, psa::test::numbered_cloud(5), nullptr);
    const auto r = f.read(path);
    EXPECT_EQ(r.cloud.size(), 5u);
    EXPECT_FALSE(r.cloud.has_ring()) << f.ext;
    EXPECT_FALSE(r.cloud.has_time()) << f.ext;
    EXPECT_FALSE(r.labels.has_value()) << f.ext;
  }
}

TEST(PclFormats, EmptyOnePointAndNonFinite) {
  TempDir tmp;
  psa::PointCloud c = psa::test::numbered_cloud(3);
  c.x[1] = std::numeric_limits<float>::quiet_NaN();
  c.z[2] = -std::numeric_limits<float>::infinity();
  for (const Format& f : kFormats) {
    const auto empty = tmp / (std::string("e") + f.ext), one = tmp / (std::string("o") + f.ext),
               bad = tmp / (std::string("n") + f.ext);
    f.write(empty, psa::PointCloud{}, nullptr);
    EXPECT_TRUE(f.read(empty).cloud.empty()) << f.ext;
    f.write(one, psa::test::numbered_cloud(1), nullptr);
    EXPECT_EQ(f.read(one).cloud.size(), 1u) << f.ext;
    f.write(bad, c, nullptr);
    const auto r = f.read(bad);
    ASSERT_EQ(r.cloud.size(), 3u) << f.ext;  // NaN/Inf points are kept in place
    EXPECT_TRUE(std::isnan(r.cloud.x[1])) << f.ext;
    EXPECT_TRUE(std::isinf(r.cloud.z[2])) << f.ext;
  }
}

TEST(PclFormats, TruncatedAndGarbageFilesAreErrors) {
  TempDir tmp;
  for (const Format& f : kFormats) {
    const auto good = tmp / (std::string("g") + f.ext), cut = tmp / (std::string("c") + f.ext),
               junk = tmp / (std::string("j") + f.ext), none = tmp / (std::string("missing") + f.ext);
    f.write(good, psa::test::numbered_cloud(100), nullptr);
    const std::string bytes = psa::test::read_bytes(good);
    psa::test::write_bytes(cut, bytes.substr(0, bytes.size() - 700));
    psa::test::expect_psa_error([&] { f.read(cut); }, {cut.filename().string()});
    psa::test::write_bytes(junk, "this is not a point cloud\n\x01\x02\x03");
    psa::test::expect_psa_error([&] { f.read(junk); }, {junk.filename().string()});
    psa::test::expect_psa_error([&] { f.read(none); }, {"does not exist"});
  }
}

// Inputs that crash or exhaust PCL 1.13 when handed to it directly; the header checks must refuse them first.
TEST(PclFormats, MalformedHeadersNeverReachPcl) {
  TempDir tmp;
  const auto expect_bad = [&](const std::string& name, const std::string& bytes, const std::string& part) {
    psa::test::write_bytes(tmp / name, bytes);
    const auto read = name.ends_with(".pcd") ? &psa::data::read_pcd : &psa::data::read_ply;
    psa::test::expect_psa_error([&] { read(tmp / name); }, {name, part});
  };
  const std::string head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n";
  expect_bad("empty.pcd", "", "no 'DATA' line");  // segfaults PCDReader::read
  expect_bad("nodata.pcd", head + "POINTS 2\n", "no 'DATA' line");
  expect_bad("size.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA binary\n", "2 SIZE");
  expect_bad("type.pcd", "FIELDS x y z\nSIZE 4 4 2\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n",
             "TYPE F / SIZE 2");
  expect_bad("points.pcd", head + "POINTS 3\nDATA ascii\n1 2 3\n4 5 6\n", "POINTS 3 but WIDTH x HEIGHT = 2");
  expect_bad("keyword.pcd", "HELLO 1\n" + head + "POINTS 2\nDATA ascii\n", "unexpected header line");
  expect_bad("cut.pcd", head + "POINTS 2\nDATA binary\n" + std::string(20, '\0'), "20 data bytes");
  expect_bad(
      "huge.pcd",
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1000000000000\nHEIGHT 1\nPOINTS 1000000000000\nDATA ascii\n1 2 3\n",
      "cannot hold");
  expect_bad("comp.pcd",
             head + "POINTS 2\nDATA binary_compressed\n" +
                 std::string("\xff\xff\x00\x00\x18\x00\x00\x00"
                             "abc",
                             11),
             "compressed block of 65535 bytes");
  expect_bad("comp2.pcd",
             head + "POINTS 2\nDATA binary_compressed\n" +
                 std::string("\x03\x00\x00\x00\x10\x00\x00\x00"
                             "abc",
                             11),
             "unpacks to 16 bytes");
  expect_bad("data.pcd", head + "POINTS 2\nDATA zip\n", "unsupported PCD DATA 'zip'");
  expect_bad("comp0.pcd",
             "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 0\nHEIGHT 1\nPOINTS 0\nDATA binary_compressed\n" +
                 std::string("\x00\x00\x00\x00\x00\xff\xff\xff", 8),
             "unpacks to 4294967040 bytes");  // PCL would allocate 4 GB for a cloud of no points
  // PCL reads on after DATA and takes a data line starting with a keyword as header (found by fuzzing: garbage sizes).
  expect_bad("after.pcd", head + "POINTS 2\nDATA binary\nCOLUMNS" + std::string(17, '\x01'), "starts with 'COLUMNS'");
  expect_bad("blank.pcd", "VERSION 0.7\n \x0b\n" + head.substr(12) + "POINTS 2\nDATA ascii\n1 2 3\n4 5 6\n", "line 2 holds only blanks");
  expect_bad("cr.pcd", "VERSION 0.7\r\n\r\n" + head.substr(12) + "POINTS 2\nDATA ascii\n1 2 3\n4 5 6\n", "line 2 holds only blanks");
  expect_bad("twice.pcd", head + "POINTS 9999999999999\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n", "repeats POINTS (line 9)");
  expect_bad("after2.pcd", head + "POINTS 2\nDATA ascii\n\n# note\nVERSION 1\n  WIDTHS 3\n1 2 3\n4 5 6\n", "'WIDTH'");
  const std::string ply = "ply\nformat binary_little_endian 1.0\n";
  expect_bad(
      "huge.ply",
      ply + "element vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\nabc",
      "need at least 12000000000000");  // PCL would try to allocate 12 TB
  expect_bad("magic.ply", "plyx\nformat ascii 1.0\nend_header\n", "does not start with 'ply'");
  expect_bad("noend.ply", ply + "element vertex 1\n", "no 'end_header'");
  expect_bad("type.ply", ply + "element vertex 1\nproperty half x\nend_header\n", "unknown PLY property type");
  expect_bad("fmt.ply", "ply\nformat xml 1.0\nend_header\n", "bad PLY format");
  expect_bad("prop.ply", "ply\nformat ascii 1.0\nproperty float x\nend_header\n", "property before any element");
  expect_bad("ascii.ply",
             "ply\nformat ascii 1.0\nelement vertex 1000\nproperty float x\nproperty float y\n"
             "property float z\nend_header\n1 2 3\n",
             "cannot hold");
  // PCL sizes its buffer by obj_info num_cols x num_rows (found by fuzzing): both before the vertex element, or a
  // single one after it (the vertex element set N x 1 first) are overruns.
  const std::string xyz = "property float x\nproperty float y\nproperty float z\nend_header\n" + std::string(36, '\0');
  expect_bad("cols.ply", ply + "obj_info num_cols 2\nobj_info num_rows 2\nelement vertex 3\n" + xyz, "2 x 2 points");
  expect_bad("late.ply", ply + "element vertex 3\nobj_info num_cols 2\n" + xyz, "2 x 1 points");
  expect_bad("late2.ply", ply + "element vertex 3\nobj_info num_rows\t3\n" + xyz, "3 x 3 points");
}

TEST(PclFormats, EmptyPcdHeaderLinesAreSkippedAsPclDoes) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "e.pcd", "VERSION 0.7\n\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\n\nHEIGHT 1\n"
                                        "POINTS 2\nDATA ascii\n1 2 3\n4 5 6\n");
  EXPECT_EQ(psa::data::read_pcd(tmp / "e.pcd").cloud.size(), 2u);
}

TEST(PclFormats, ObjInfoAsPclReadsItIsAccepted) {
  TempDir tmp;
  const std::string ply = "ply\nformat binary_little_endian 1.0\n";
  const std::string xyz = "property float x\nproperty float y\nproperty float z\nend_header\n" +
                          psa::test::float_bytes({1, 2, 3, 4, 5, 6, 7, 8, 9});
  // One value before the vertex element is replaced by N x 1; PCL splits at spaces and tabs only, so
  // "num_rows\v2" is not a num_rows line for it.
  for (const std::string& info : {std::string("obj_info num_cols 3\nobj_info num_rows 1\n"), std::string("obj_info num_cols 7\n"),
                                  std::string("obj_info num_rows\v2\n")}) {
    psa::test::write_bytes(tmp / "ok.ply", ply + info + "element vertex 3\n" + xyz);
    EXPECT_EQ(psa::data::read_ply(tmp / "ok.ply").cloud.size(), 3u) << info;
  }
  psa::test::write_bytes(tmp / "after.ply", ply + "element vertex 3\nobj_info num_cols 3\nobj_info num_rows 1\n" + xyz);
  EXPECT_EQ(psa::data::read_ply(tmp / "after.ply").cloud.size(), 3u);
}

TEST(PclFormats, ValidBinaryCompressedPcdPassesTheChecks) {
  // LZF stream of one literal run (control byte 23 = 24 literal bytes); the payload is field-major: x0 x1 y0 y1 z0 z1.
  TempDir tmp;
  const std::string payload = psa::test::float_bytes({1, 4, 2, 5, 3, 6});
  std::string block = std::string("\x19\x00\x00\x00\x18\x00\x00\x00", 8) + "\x17" + payload;
  psa::test::write_bytes(tmp / "c.pcd",
                         "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\n"
                         "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA binary_compressed\n" +
                             block);
  const auto r = psa::data::read_pcd(tmp / "c.pcd");
  ASSERT_EQ(r.cloud.size(), 2u);
  EXPECT_EQ(r.cloud.x, (std::vector<float>{1, 4}));
  EXPECT_EQ(r.cloud.z, (std::vector<float>{3, 6}));
}

// Every prefix of a valid file, and every header byte replaced by a few troublesome ones, is either read or
// rejected with psa::Error; anything else (a crash, another exception type) fails the test.
TEST(PclFormats, TruncationsAndByteFlipsNeverCrash) {
  TempDir tmp;
  const psa::PointCloud c = cloud_with_ring_and_time(3);
  const std::vector<std::uint32_t> labels = {1, 2, 3};
  std::size_t rejected = 0, read = 0;
  for (const Format& f : kFormats) {
    const auto good = tmp / (std::string("good") + f.ext);
    f.write(good, c, &labels);
    const std::string bytes = psa::test::read_bytes(good);
    const std::size_t header_end = bytes.find(f.ext == std::string(".pcd") ? "DATA binary\n" : "end_header\n");
    ASSERT_NE(header_end, std::string::npos);
    std::size_t probes = 0;
    const auto attempt = [&](const std::string& content) {
      // A fresh name each time: rewriting one file in place makes ext4 flush it on close (auto_da_alloc),
      // which costs milliseconds per probe.
      const auto probe = tmp / ("probe" + std::to_string(probes++) + f.ext);
      psa::test::write_bytes(probe, content);
      try {
        f.read(probe);
        ++read;
      } catch (const psa::Error&) {
        ++rejected;
      }
      std::filesystem::remove(probe);
    };
    for (std::size_t n = 0; n < bytes.size(); ++n) attempt(bytes.substr(0, n));
    for (std::size_t i = 0; i < header_end + 12; ++i)
      for (char b : {'\0', '9', ' ', '\n', '\xff'}) {
        std::string flipped = bytes;
        flipped[i] = b;
        attempt(flipped);
      }
  }
  EXPECT_GT(rejected, 0u);
  EXPECT_GT(read, 0u);  // harmless flips (comments, the viewpoint) still read
}

TEST(PclFormats, MismatchedLabelsAreRefusedOnWrite) {
  TempDir tmp;
  const std::vector<std::uint32_t> labels(2, 0);
  psa::test::expect_psa_error([&] { psa::data::write_pcd(tmp / "a.pcd", psa::test::numbered_cloud(3), &labels); },
                              {"labels has 2 entries, cloud has 3 points"});
  EXPECT_FALSE(std::filesystem::exists(tmp / "a.pcd"));
}

TEST(PclFormats, OusterStyleAsciiPcd) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "os.pcd",
                         "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity t ring\n"
                         "SIZE 4 4 4 4 4 2\nTYPE F F F F U U\nCOUNT 1 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\n"
                         "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3 10 500000000 5\n4 5 6 20 1000 127\n");
  const auto r = psa::data::read_pcd(tmp / "os.pcd");
  ASSERT_EQ(r.cloud.size(), 2u);
  EXPECT_EQ(r.cloud.intensity[1], 20.0f);
  EXPECT_EQ(r.cloud.ring, (std::vector<std::uint16_t>{5, 127}));
  EXPECT_FLOAT_EQ(r.cloud.time[0], 0.5f);  // Ouster 't' is nanoseconds
}

TEST(PclFormats, AsciiPlyWithoutOptionalFieldsAndMissingXyz) {
  TempDir tmp;
  psa::test::write_bytes(tmp / "a.ply",
                         "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                         "property float z\nproperty uchar intensity\nend_header\n1 2 3 4\n5 6 7 8\n");
  const auto r = psa::data::read_ply(tmp / "a.ply");
  ASSERT_EQ(r.cloud.size(), 2u);
  EXPECT_EQ(r.cloud.z[1], 7.0f);
  EXPECT_EQ(r.cloud.intensity[1], 8.0f);
  psa::test::write_bytes(tmp / "noz.pcd",
                         "VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\n"
                         "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n1 2\n");
  psa::test::expect_psa_error([&] { psa::data::read_pcd(tmp / "noz.pcd"); }, {"noz.pcd", "no x, y, z"});
}

TEST(PclFormats, ReadFrameFindsPcdAndPlyWithoutSetup) {
  // Linking psa_data_pcl alone registers the readers (nothing here calls enable_pcl_formats).
  TempDir tmp;
  const psa::PointCloud c = cloud_with_ring_and_time(4);
  const std::vector<std::uint32_t> labels = {psa::data::make_label(40, 0), 10, 10, psa::data::make_label(252, 2)};
  psa::data::write_pcd(tmp / "f.pcd", c, &labels);
  psa::data::write_ply(tmp / "g.ply", c, nullptr);
  const auto frames = psa::data::discover_frames(tmp.path());
  ASSERT_EQ(frames.size(), 2u);
  const psa::data::Frame f = psa::data::read_frame(frames[0]);
  EXPECT_EQ(f.format, psa::data::FrameFormat::pcd);
  EXPECT_EQ(f.cloud.ring, c.ring);
  ASSERT_TRUE(f.has_labels());
  EXPECT_EQ(f.labels->semantic, (std::vector<std::uint16_t>{40, 10, 10, 252}));
  EXPECT_EQ(f.labels->instance[3], 2);
  const psa::data::Frame g = psa::data::read_frame(frames[1]);
  EXPECT_EQ(g.format, psa::data::FrameFormat::ply);
  EXPECT_FALSE(g.has_labels());
  EXPECT_EQ(g.cloud.size(), 4u);
}

TEST(PclFormats, ConvertsARealFrame) {
  PSA_REQUIRE_REAL_FRAME(path, "semkitti_00_000000.bin");
  TempDir tmp;
  const psa::PointCloud c = psa::data::read_kitti_bin(path);
  psa::data::write_pcd(tmp / "s.pcd", c);
  psa::test::expect_same_points(c, psa::data::read_pcd(tmp / "s.pcd").cloud);
}

}  // namespace
