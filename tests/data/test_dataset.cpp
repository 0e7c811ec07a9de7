#include <gtest/gtest.h>

#include <iostream>
#include <sstream>

#include "data_test_helpers.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/npy.hpp"
#include "psa/data/nuscenes.hpp"
#include "psa/data/ring_sidecar.hpp"
#include "psa/data/waymo.hpp"
#include "test_support.hpp"

namespace {
namespace fs = std::filesystem;
using psa::data::DiscoveryParams;
using psa::data::FrameFormat;
using psa::data::FrameRef;
using psa::test::TempDir;

void touch_kitti(const fs::path& p, std::size_t points = 2) {
  fs::create_directories(p.parent_path());
  psa::data::write_kitti_bin(p, psa::test::numbered_cloud(points));
}

std::vector<std::string> ids_of(const std::vector<FrameRef>& frames) {
  std::vector<std::string> ids;
  for (const auto& f : frames) ids.push_back(f.id);
  return ids;
}

// sequences/00 with two scans (one labelled), sequences/01 with one scan.
fs::path make_semantickitti(const TempDir& tmp) {
  const fs::path root = tmp / "kitti";
  touch_kitti(root / "sequences/00/velodyne/000000.bin");
  touch_kitti(root / "sequences/00/velodyne/000001.bin");
  psa::data::write_semantickitti_labels(root / "sequences/00/labels/000000.label", {10, 40});
  touch_kitti(root / "sequences/01/velodyne/000000.bin");
  fs::create_directories(root / "sequences/02");  // a sequence without velodyne/ is not one
  return root;
}

TEST(Discovery, SemanticKittiFromRootSequencesOrOneSequence) {
  TempDir tmp;
  const fs::path root = make_semantickitti(tmp);
  const auto frames = psa::data::discover_frames(root);
  EXPECT_EQ(ids_of(frames), (std::vector<std::string>{"00/000000", "00/000001", "01/000000"}));
  EXPECT_EQ(frames[0].labels, root / "sequences/00/labels/000000.label");
  EXPECT_EQ(frames[0].format, FrameFormat::semantickitti);
  EXPECT_TRUE(frames[1].labels.empty());
  EXPECT_EQ(frames[1].format, FrameFormat::kitti);
  EXPECT_EQ(ids_of(psa::data::discover_frames(root / "sequences")), ids_of(frames));
  EXPECT_EQ(ids_of(psa::data::discover_frames(root / "sequences/00")),
            (std::vector<std::string>{"00/000000", "00/000001"}));
}

TEST(Discovery, ExplicitKittiIgnoresLabels) {
  TempDir tmp;
  const fs::path root = make_semantickitti(tmp);
  DiscoveryParams p;
  p.format = FrameFormat::kitti;
  for (const FrameRef& f : psa::data::discover_frames(root, p)) {
    EXPECT_TRUE(f.labels.empty()) << f.id;
    EXPECT_EQ(f.format, FrameFormat::kitti);
  }
  p.format = FrameFormat::semantickitti;
  EXPECT_FALSE(psa::data::discover_frames(root, p)[0].labels.empty());
}

TEST(Discovery, KittiObjectFolderUsesStems) {
  TempDir tmp;
  touch_kitti(tmp / "training/velodyne/000008.bin");
  const auto frames = psa::data::discover_frames(tmp / "training");
  EXPECT_EQ(ids_of(frames), std::vector<std::string>{"000008"});
}

// samples/LIDAR_TOP with two keyframes; one label found through the tables, one by file name.
fs::path make_nuscenes(const TempDir& tmp) {
  const fs::path root = tmp / "nuscenes";
  psa::PointCloud c = psa::test::numbered_cloud(3);
  c.ring = {0, 1, 2};
  fs::create_directories(root / "samples/LIDAR_TOP");
  fs::create_directories(root / "sweeps/LIDAR_TOP");
  fs::create_directories(root / "lidarseg/v1.0-mini");
  fs::create_directories(root / "v1.0-mini");
  psa::data::write_nuscenes_pcd_bin(root / "samples/LIDAR_TOP/n008__LIDAR_TOP__100.pcd.bin", c);
  psa::data::write_nuscenes_pcd_bin(root / "samples/LIDAR_TOP/n008__LIDAR_TOP__200.pcd.bin", c);
  psa::data::write_nuscenes_pcd_bin(root / "sweeps/LIDAR_TOP/n008__LIDAR_TOP__150.pcd.bin", c);
  psa::data::write_nuscenes_lidarseg(root / "lidarseg/v1.0-mini/tok100_lidarseg.bin", {17, 24, 0});
  psa::data::write_nuscenes_lidarseg(root / "lidarseg/v1.0-mini/n008__LIDAR_TOP__200_lidarseg.bin", {1, 2, 3});
  psa::test::write_bytes(root / "v1.0-mini/sample_data.json",
                         R"([{"token": "tok100", "filename": "samples/LIDAR_TOP/n008__LIDAR_TOP__100.pcd.bin"},
                             {"token": "cam1", "filename": "samples/CAM_FRONT/n008__CAM_FRONT__100.jpg"}])");
  psa::test::write_bytes(root / "v1.0-mini/lidarseg.json",
                         R"([{"token": "l1", "sample_data_token": "tok100",
                              "filename": "lidarseg/v1.0-mini/tok100_lidarseg.bin"}])");
  return root;
}

TEST(Discovery, NuscenesSamplesWithLidarseg) {
  TempDir tmp;
  const fs::path root = make_nuscenes(tmp);
  const auto frames = psa::data::discover_frames(root);
  EXPECT_EQ(ids_of(frames), (std::vector<std::string>{"n008__LIDAR_TOP__100", "n008__LIDAR_TOP__200"}));
  EXPECT_EQ(frames[0].labels, root / "lidarseg/v1.0-mini/tok100_lidarseg.bin");
  EXPECT_EQ(frames[1].labels, root / "lidarseg/v1.0-mini/n008__LIDAR_TOP__200_lidarseg.bin");
  EXPECT_EQ(frames[0].format, FrameFormat::nuscenes);
  EXPECT_EQ(ids_of(psa::data::discover_frames(root / "samples/LIDAR_TOP")), ids_of(frames));
  const auto f = psa::data::read_frame(frames[0]);
  EXPECT_EQ(f.labels->semantic, (std::vector<std::uint16_t>{17, 24, 0}));
}

TEST(Discovery, NuscenesVersionMustExistWhenNamed) {
  TempDir tmp;
  const fs::path root = make_nuscenes(tmp);
  DiscoveryParams p;
  p.nuscenes_version = "v1.0-trainval";
  psa::test::expect_psa_error([&] { psa::data::discover_frames(root, p); }, {"v1.0-trainval", "does not exist"});
}

TEST(Discovery, NuscenesBrokenTableIsAnError) {
  TempDir tmp;
  const fs::path root = make_nuscenes(tmp);
  psa::test::write_bytes(root / "v1.0-mini/lidarseg.json", "[{\"token\": ");
  psa::test::expect_psa_error([&] { psa::data::discover_frames(root); }, {"lidarseg.json", "invalid nuScenes table"});
}

TEST(Discovery, FlatFolderOfMixedFormats) {
  TempDir tmp;
  const fs::path d = tmp / "flat";
  touch_kitti(d / "a.bin", 4);
  psa::data::write_semantickitti_labels(d / "a.label", {1, 2, 3, 4});
  psa::data::write_ring_sidecar(d / "a.bin.ring.u16", {0, 0, 1, 1});
  psa::data::write_nuscenes_pcd_bin(d / "b.pcd.bin", psa::test::numbered_cloud(1));
  psa::data::write_nuscenes_lidarseg(d / "b_lidarseg.bin", {17});
  psa::data::write_waymo_npy(d / "c.npy", {psa::test::numbered_cloud(1), {}, {}});
  psa::test::write_bytes(d / "d.pcd", "");
  psa::test::write_bytes(d / "e.ply", "");
  psa::test::write_bytes(d / "README.md", "notes");
  psa::test::write_bytes(d / ".hidden.bin", "");
  psa::test::write_bytes(d / "f.bin.psa-tmp.99.0", "");
  const auto frames = psa::data::discover_frames(d);
  ASSERT_EQ(ids_of(frames), (std::vector<std::string>{"a", "b", "c", "d", "e"}));
  EXPECT_EQ(frames[0].labels, d / "a.label");
  EXPECT_EQ(frames[0].rings, d / "a.bin.ring.u16");
  EXPECT_EQ(frames[0].format, FrameFormat::semantickitti);
  EXPECT_EQ(frames[1].format, FrameFormat::nuscenes);
  EXPECT_EQ(frames[1].labels, d / "b_lidarseg.bin");
  EXPECT_EQ(frames[2].format, FrameFormat::waymo);
  EXPECT_EQ(frames[3].format, FrameFormat::pcd);
  EXPECT_EQ(frames[4].format, FrameFormat::ply);
  DiscoveryParams p;
  p.format = FrameFormat::waymo;
  EXPECT_EQ(ids_of(psa::data::discover_frames(d, p)), std::vector<std::string>{"c"});
}

TEST(Discovery, SequenceSubfoldersAndLabelsDir) {
  TempDir tmp;
  const fs::path d = tmp / "waymo_processed_data";
  fs::create_directories(d / "segment-1");
  fs::create_directories(d / "segment-2");
  psa::data::write_waymo_npy(d / "segment-1/0000.npy", {psa::test::numbered_cloud(2), {}, {}});
  psa::data::write_waymo_npy(d / "segment-1/0001.npy", {psa::test::numbered_cloud(2), {}, {}});
  psa::data::write_waymo_npy(d / "segment-2/0000.npy", {psa::test::numbered_cloud(2), {}, {}});
  fs::create_directories(tmp / "seg_labels/segment-1");
  psa::data::write_npy(tmp / "seg_labels/segment-1/0001.npy",
                       psa::data::make_npy(std::vector<std::int32_t>{5, 6}, {2}));
  DiscoveryParams p;
  p.labels_dir = tmp / "seg_labels";
  const auto frames = psa::data::discover_frames(d, p);
  EXPECT_EQ(ids_of(frames), (std::vector<std::string>{"segment-1/0000", "segment-1/0001", "segment-2/0000"}));
  EXPECT_TRUE(frames[0].labels.empty());
  EXPECT_EQ(frames[1].labels, tmp / "seg_labels/segment-1/0001.npy");
  EXPECT_EQ(psa::data::read_frame(frames[1]).labels->semantic, (std::vector<std::uint16_t>{5, 6}));
  p.labels_dir = tmp / "missing_labels";
  psa::test::expect_psa_error([&] { psa::data::discover_frames(d, p); }, {"missing_labels", "does not exist"});
}

TEST(Discovery, DuplicateIdsNameBothFiles) {
  TempDir tmp;
  touch_kitti(tmp / "x.bin");
  psa::data::write_waymo_npy(tmp / "x.npy", {psa::test::numbered_cloud(1), {}, {}});
  psa::test::expect_psa_error([&] { psa::data::discover_frames(tmp.path()); },
                              {"duplicate frame id 'x'", "x.bin", "x.npy"});
}

TEST(Discovery, MissingOrEmptyDataset) {
  TempDir tmp;
  psa::test::expect_psa_error([&] { psa::data::discover_frames(tmp / "nowhere"); }, {"nowhere", "does not exist"});
  fs::create_directories(tmp / "empty");
  psa::test::expect_psa_error([&] { psa::data::discover_frames(tmp / "empty"); }, {"empty", "no frames found"});
}

TEST(Discovery, SingleFrameFile) {
  TempDir tmp;
  const fs::path root = make_semantickitti(tmp);
  const auto frames = psa::data::discover_frames(root / "sequences/00/velodyne/000000.bin");
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].id, "00/000000");
  EXPECT_EQ(frames[0].labels, root / "sequences/00/labels/000000.label");
}

TEST(FrameList, CommentsBlankLinesAndRelativePaths) {
  TempDir tmp;
  const fs::path root = make_semantickitti(tmp);
  touch_kitti(tmp / "loose/z.bin");
  std::istringstream list("# a comment\n\n  kitti/sequences/00/velodyne/000001.bin  \r\n" +
                          (tmp / "loose/z.bin").string() +
                          "\n   # indented comment\nkitti/sequences/00/velodyne/000000.bin\n");
  const auto frames = psa::data::read_frame_list(list, "list.txt", tmp.path());
  EXPECT_EQ(ids_of(frames), (std::vector<std::string>{"00/000000", "00/000001", "z"}));
  EXPECT_EQ(frames[0].labels, tmp / "kitti/sequences/00/labels/000000.label");
  std::istringstream empty("# nothing\n\n");
  EXPECT_TRUE(psa::data::read_frame_list(empty, "empty.txt", tmp.path()).empty());
}

TEST(FrameList, MissingFileNamesListAndLine) {
  TempDir tmp;
  touch_kitti(tmp / "a.bin");
  std::istringstream list("a.bin\n# c\nb.bin\n");
  psa::test::expect_psa_error([&] { psa::data::read_frame_list(list, "frames.txt", tmp.path()); },
                              {"frames.txt:3", "does not exist", "b.bin"});
  std::istringstream wrong("a.bin\nREADME.md\n");
  psa::test::write_bytes(tmp / "README.md", "x");
  psa::test::expect_psa_error([&] { psa::data::read_frame_list(wrong, "frames.txt", tmp.path()); },
                              {"frames.txt:2", "not a point file"});
  std::istringstream twice("a.bin\n" + (tmp / "a.bin").string() + "\n");
  psa::test::expect_psa_error([&] { psa::data::read_frame_list(twice, "frames.txt", tmp.path()); },
                              {"duplicate frame id 'a'"});
}

TEST(FrameList, FromFileAndFromStdin) {
  TempDir tmp;
  touch_kitti(tmp / "frames/a.bin");
  touch_kitti(tmp / "frames/b.bin");
  psa::test::write_bytes(tmp / "frames/list.txt", "b.bin\na.bin\n");  // relative to the list's folder
  EXPECT_EQ(ids_of(psa::data::discover_frames(tmp / "frames/list.txt")), (std::vector<std::string>{"a", "b"}));

  std::istringstream in((tmp / "frames/a.bin").string() + "\n");
  std::streambuf* saved = std::cin.rdbuf(in.rdbuf());
  std::vector<FrameRef> frames;
  try {
    frames = psa::data::discover_frames("-");
  } catch (...) {
    std::cin.rdbuf(saved);
    throw;
  }
  std::cin.rdbuf(saved);
  EXPECT_EQ(ids_of(frames), std::vector<std::string>{"a"});
}

TEST(FrameId, ValidationAndCachePaths) {
  EXPECT_NO_THROW(psa::data::check_frame_id("00/000123"));
  EXPECT_NO_THROW(psa::data::check_frame_id("n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951"));
  for (const char* bad : {"", "a/b/c", "/a", "a/", "..", "../a", "a/.", "a\\b", "a\nb"})
    EXPECT_THROW(psa::data::check_frame_id(bad), psa::Error) << bad;
  EXPECT_EQ(psa::data::cache_path("/c", "00/000001", "clusters"), fs::path("/c/00/000001.clusters"));
  EXPECT_EQ(psa::data::cache_path("/c", "x", ".npy"), fs::path("/c/x.npy"));
  EXPECT_THROW(psa::data::cache_path("/c", "x", ""), psa::Error);
  EXPECT_THROW(psa::data::cache_path("/c", "a/b/c", "npy"), psa::Error);
}

}  // namespace
