// Writes the generated seeds of tests/fuzz/corpus/<target>/ with the project's own writers, plus a few
// cut-down real frames from ../shared/data/real (a few KB each; whole real frames never go into the repo).
// Usage: psa-make-fuzz-corpus <corpus dir> [<shared dir>]
#include <pcl/io/pcd_io.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/labels_i32.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/npy.hpp"
#include "psa/data/nuscenes.hpp"
#include "psa/data/pcl_formats.hpp"
#include "psa/data/ring_sidecar.hpp"
#include "psa/data/waymo.hpp"

namespace fs = std::filesystem;

namespace {

fs::path g_root;

fs::path seed(const std::string& target, const std::string& name) {
  fs::create_directories(g_root / target);
  return g_root / target / name;
}

void text(const std::string& target, const std::string& name, const std::string& body) {
  psa::write_file_atomic(seed(target, name), body);
}

psa::PointCloud cloud(int n, bool rings = false) {
  psa::PointCloud c;
  for (int i = 0; i < n; ++i) {
    c.push_back(1.0f + i, 0.5f * i, -1.7f + 0.01f * i, 0.1f * (i % 10));
    if (rings) c.ring.push_back(static_cast<std::uint16_t>(i % 4));
  }
  return c;
}

// The first `bytes` bytes of a real file (rounded down to `record` bytes), or nothing if it is absent.
void real_prefix(const fs::path& shared, const std::string& file, std::size_t bytes, std::size_t record,
                 const std::string& target, const std::string& name) {
  const fs::path src = shared / "data/real" / file;
  if (!fs::exists(src)) return;
  std::string all = psa::read_file(src);
  all.resize(std::min(all.size(), bytes / record * record));
  psa::write_file_atomic(seed(target, name), all);
}

psa::cache::Provenance provenance() {
  psa::cache::Provenance p;
  p.source = {64, 0x1234};
  p.params_hash = 42;
  p.tool_version = "psa-ssl fuzz";
  p.metadata_json = R"({"tool":"psa-cluster"})";
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR [SHARED_DIR]\n", argv[0]);
    return 2;
  }
  g_root = argv[1];
  const fs::path shared = argc > 2 ? fs::path(argv[2]) : fs::path();
  const float nan = std::numeric_limits<float>::quiet_NaN();

  // KITTI .bin
  psa::write_file_atomic(seed("kitti_bin", "empty.bin"), "");
  psa::data::write_kitti_bin(seed("kitti_bin", "one.bin"), cloud(1));
  psa::data::write_kitti_bin(seed("kitti_bin", "twenty.bin"), cloud(20));
  auto with_nan = cloud(4);
  with_nan.x[2] = nan;
  psa::data::write_kitti_bin(seed("kitti_bin", "nan.bin"), with_nan);
  real_prefix(shared, "semkitti_00_000000.bin", 4096, 16, "kitti_bin", "real_semkitti_4k.bin");

  // SemanticKITTI .label
  std::vector<std::uint32_t> labels;
  for (int i = 0; i < 20; ++i) labels.push_back(psa::data::make_label(static_cast<std::uint16_t>(10 + i), i % 3));
  psa::data::write_semantickitti_labels(seed("semantickitti_label", "twenty.label"), labels);
  psa::data::write_semantickitti_labels(seed("semantickitti_label", "one.label"), {40});
  psa::write_file_atomic(seed("semantickitti_label", "odd.label"), std::string(7, '\1'));
  real_prefix(shared, "semkitti_00_000000.label", 2048, 4, "semantickitti_label", "real_semkitti_2k.label");

  // nuScenes .pcd.bin and lidarseg
  psa::data::write_nuscenes_pcd_bin(seed("nuscenes_pcd_bin", "twenty.pcd.bin"), cloud(20, true));
  psa::data::write_nuscenes_pcd_bin(seed("nuscenes_pcd_bin", "one.pcd.bin"), cloud(1, true));
  std::string bad_ring = psa::read_file(seed("nuscenes_pcd_bin", "one.pcd.bin"));
  const float half = 2.5f;
  bad_ring.replace(16, 4, reinterpret_cast<const char*>(&half), 4);
  psa::write_file_atomic(seed("nuscenes_pcd_bin", "fractional_ring.pcd.bin"), bad_ring);
  real_prefix(shared, "nuscenes_LIDAR_TOP_1532402927647951.pcd.bin", 4000, 20, "nuscenes_pcd_bin",
              "real_nuscenes_4k.pcd.bin");
  psa::data::write_nuscenes_lidarseg(seed("nuscenes_lidarseg", "twenty_lidarseg.bin"),
                                     std::vector<std::uint8_t>(20, 17));
  psa::data::write_nuscenes_lidarseg(seed("nuscenes_lidarseg", "one_lidarseg.bin"), {24});
  psa::data::write_nuscenes_lidarseg(seed("nuscenes_lidarseg", "range_lidarseg.bin"), {0, 31, 32, 255});

  // .npy: Waymo points in several dtypes and orders, label arrays, version 2 and 3 headers
  psa::data::WaymoPoints wp;
  wp.cloud = cloud(8);
  psa::data::write_waymo_npy(seed("npy", "waymo_f4.npy"), wp);
  std::vector<double> f8(8 * 6);
  for (std::size_t i = 0; i < f8.size(); ++i) f8[i] = 0.25 * static_cast<double>(i);
  psa::write_file_atomic(seed("npy", "waymo_f8.npy"), psa::data::encode_npy(psa::data::make_npy(f8, {8, 6})));
  auto fortran = psa::data::make_npy(f8, {6, 8});
  fortran.fortran_order = true;
  fortran.shape = {8, 6};
  psa::write_file_atomic(seed("npy", "waymo_fortran.npy"), psa::data::encode_npy(fortran));
  psa::write_file_atomic(seed("npy", "labels_i4.npy"),
                         psa::data::encode_npy(psa::data::make_npy(std::vector<std::int32_t>{0, 1, 22, 5}, {4})));
  psa::write_file_atomic(seed("npy", "labels_u8.npy"),
                         psa::data::encode_npy(psa::data::make_npy(std::vector<std::uint64_t>{1, 2}, {2, 1})));
  const std::uint8_t flags[3] = {1, 0, 1};
  psa::write_file_atomic(seed("npy", "bool.npy"),
                         psa::data::encode_npy(psa::data::make_npy_raw({psa::data::NpyKind::boolean, 1, false}, {3},
                                                                       flags, 3)));
  psa::write_file_atomic(seed("npy", "scalar.npy"),
                         psa::data::encode_npy(psa::data::make_npy(std::vector<float>{1.5f}, {})));
  auto big_endian = psa::data::make_npy(std::vector<std::int16_t>{1, 2, 3}, {3});
  big_endian.dtype.big_endian = true;
  psa::write_file_atomic(seed("npy", "big_endian_i2.npy"), psa::data::encode_npy(big_endian));
  std::string v2 = psa::data::encode_npy(psa::data::make_npy(std::vector<float>{1, 2, 3, 4, 5, 6}, {1, 6}));
  // Version 2.0: a 4-byte header length. Re-pad the same dict so the file is still a valid array.
  {
    const std::uint16_t hlen = static_cast<std::uint16_t>(static_cast<unsigned char>(v2[8]) |
                                                          (static_cast<unsigned char>(v2[9]) << 8));
    std::string dict = v2.substr(10, hlen);
    const std::string payload = v2.substr(10 + hlen);
    dict.pop_back();  // '\n'
    while ((12 + dict.size() + 1) % 64) dict += ' ';
    dict += '\n';
    const std::uint32_t len = static_cast<std::uint32_t>(dict.size());
    std::string out = "\x93NUMPY";
    out += '\x02';
    out += '\x00';
    out.append(reinterpret_cast<const char*>(&len), 4);
    psa::write_file_atomic(seed("npy", "version2.npy"), out + dict + payload);
    out[6] = '\x03';
    psa::write_file_atomic(seed("npy", "version3.npy"), out + dict + payload);
  }

  // PCD: binary (our writer), ASCII and binary_compressed (PCL's writer), with and without labels
  const auto c20 = cloud(20, true);
  psa::data::write_pcd(seed("pcd", "binary.pcd"), c20, &labels);
  psa::data::write_pcd(seed("pcd", "binary_nolabel.pcd"), cloud(3));
  {
    pcl::PointCloud<pcl::PointXYZI> pc;
    for (int i = 0; i < 12; ++i) pc.push_back(pcl::PointXYZI(1.0f * i, 2.0f, 3.0f, 0.5f));
    pcl::io::savePCDFileASCII(seed("pcd", "ascii.pcd").string(), pc);
    pcl::io::savePCDFileBinaryCompressed(seed("pcd", "compressed.pcd").string(), pc);
  }
  text("pcd", "ascii_organised.pcd",
       "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity t ring\nSIZE 4 4 4 4 4 2\nTYPE F F F F U U\n"
       "COUNT 1 1 1 1 1 1\nWIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n"
       "1 2 3 4 100 0\n0 0 0 0 0 0\nnan nan nan 0 5 1\n1e3 -2 0.5 255 7 1\n");

  // PLY: binary little-endian (our writer) and ASCII
  psa::data::write_ply(seed("ply", "binary.ply"), c20, &labels);
  psa::data::write_ply(seed("ply", "binary_nolabel.ply"), cloud(2));
  text("ply", "ascii.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "property uchar intensity\nend_header\n1 2 3 4\n0 0 0 0\n-1 -2 -3 255\n");
  text("ply", "ascii_faces.ply",
       "ply\nformat ascii 1.0\ncomment extra elements\nelement vertex 3\nproperty double x\nproperty double y\n"
       "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
       "1 2 3\n4 5 6\n7 8 9\n3 0 1 2\n");

  // Caches
  const std::vector<std::int32_t> clu = {-2, -2, -1, 0, 0, 1, 1, 1, -1, 2};
  const auto header = psa::cache::write_cluster_cache(seed("cluster_cache", "ten.clu"), clu, provenance());
  psa::cache::write_cluster_cache(seed("cluster_cache", "empty.clu"), std::vector<std::int32_t>{}, provenance());
  psa::cache::write_cluster_cache(seed("cluster_cache", "all_ground.clu"), std::vector<std::int32_t>(5, -2),
                                  provenance());
  std::vector<psa::cache::BoxRecord> boxes(3);
  boxes[0].cluster = 0;
  boxes[0].box = {1, 2, -1, 4, 2, 1.5, 0.3};
  boxes[0].points = 2;
  boxes[0].method = "lshape-closeness";
  boxes[1].cluster = 1;
  boxes[1].box = {5, -2, -1, 0.2, 0.2, 0.2, -1.0};
  boxes[1].points = 3;
  boxes[1].tag = "vol_too_small";
  boxes[1].reason = "volume 0.008 m^3 < 0.1";
  boxes[1].method = "pca";
  boxes[2] = boxes[0];
  boxes[2].cluster = 2;
  auto box_prov = provenance();
  box_prov.dependency_hash = psa::cache::content_id(header);
  psa::cache::write_box_cache(seed("box_cache", "three.box"), clu.size(), boxes, box_prov);
  psa::cache::write_box_cache(seed("box_cache", "empty.box"), 0, std::span<const psa::cache::BoxRecord>{}, box_prov);
  psa::cache::write_box_cache(seed("box_cache", "one.box"), 4, std::span(boxes).subspan(1, 1), box_prov);

  // Side files: .i32 and .ring.u16
  psa::cache::write_i32_file(seed("side_files", "labels.i32"), clu);
  psa::data::write_ring_sidecar(seed("side_files", "organised.ring.u16"), {0, 0, 1, 1, 2, 2, 3, 3});
  psa::data::write_ring_sidecar(seed("side_files", "zero_rings.ring.u16"), {0, 0, 0, 1, 0, 2});
  real_prefix(shared, "ouster128_000000.bin.ring.u16", 2048, 2, "side_files", "real_ouster_2k.ring.u16");

  // Ground-truth boxes JSON
  psa::data::GtBox gt;
  gt.box = {10, 2, -0.8, 4.2, 1.8, 1.6, 0.1};
  gt.label = 10;
  gt.instance = 3;
  gt.points = 120;
  gt.name = "car";
  psa::write_file_atomic(seed("boxes_json", "one.json"), psa::data::boxes_to_json({gt}, {{"frame", "00/000001"}}));
  psa::write_file_atomic(seed("boxes_json", "empty.json"), psa::data::boxes_to_json({}));
  const fs::path real_boxes = shared / "data/real/kitti_obj_000008_fov.boxes.json";
  if (fs::exists(real_boxes)) psa::write_file_atomic(seed("boxes_json", "real_kitti.json"), psa::read_file(real_boxes));
  text("boxes_json", "real_style.json",
       R"({"boxes": [{"center": [1, 2, 3], "lwh": [1, 1, 1], "yaw": 0, "num_pts_in_box_here": 5, "name": null}]})");
  return 0;
}
