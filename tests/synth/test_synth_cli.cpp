#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "psa/common/hash.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/kitti.hpp"
#include "psa/data/poses.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::TempDir;
using psa::test::tool;

namespace {

// One hash over every file's relative path and content.
std::uint64_t tree_hash(const fs::path& root, std::size_t* files = nullptr) {
  std::vector<fs::path> all;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) all.push_back(fs::relative(e.path(), root));
  std::sort(all.begin(), all.end());
  std::string acc;
  for (const auto& p : all) {
    acc += p.string() + ":" + psa::to_hex(psa::file_identity(root / p).hash) + "\n";
  }
  if (files) *files = all.size();
  return psa::hash64(acc);
}

std::string synth(const std::string& args) { return tool("psa-synth") + " -q " + args; }

}  // namespace

TEST(SynthCli, DeterministicForAnyJobCount) {
  TempDir tmp;
  const auto a = tmp / "a", b = tmp / "b", c = tmp / "c";
  const std::string common = " --sequences 2 --frames 2 --sensor v32 --seed 5";
  ASSERT_EQ(run_command(synth("--out " + a.string() + common + " --jobs 1")).exit_code, 0);
  ASSERT_EQ(run_command(synth("--out " + b.string() + common + " --jobs 2")).exit_code, 0);
  ASSERT_EQ(run_command(synth("--out " + c.string() + " --sequences 2 --frames 2 --sensor v32 --seed 6")).exit_code, 0);
  std::size_t files = 0;
  EXPECT_EQ(tree_hash(a, &files), tree_hash(b));
  EXPECT_EQ(files, 2u * (2 + 2 * 3));  // meta.json + poses.txt + (bin, label, json) per frame
  EXPECT_NE(tree_hash(a), tree_hash(c));
}

TEST(SynthCli, WritesTheSemanticKittiLayout) {
  TempDir tmp;
  const auto out = tmp / "ds";
  const auto r = run_command(synth("--out " + out.string() + " --sequences 1 --first-sequence 3 --frames 3 --sensor v64 --seed 1"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const fs::path seq = out / "sequences" / "03";
  const auto meta = nlohmann::json::parse(psa::test::read_bytes(seq / "meta.json"));
  EXPECT_EQ(meta["sensor"], "v64");
  EXPECT_EQ(meta["sensor_name"], "velodyne-hdl64e");
  EXPECT_DOUBLE_EQ(meta["sensor_height_m"].get<double>(), 1.73);
  EXPECT_EQ(meta["seed"], 1);
  EXPECT_EQ(meta["frames"], 3);
  const std::string poses = psa::test::read_bytes(seq / "poses.txt");
  EXPECT_EQ(std::count(poses.begin(), poses.end(), '\n'), 3);
  for (const char* f : {"000000", "000001", "000002"}) {
    const auto cloud = psa::data::read_kitti_bin(seq / "velodyne" / (std::string(f) + ".bin"));
    const auto labels = psa::data::read_semantickitti_labels(seq / "labels" / (std::string(f) + ".label"),
                                                             static_cast<std::int64_t>(cloud.size()));
    EXPECT_GT(cloud.size(), 100000u);
    const auto boxes = psa::data::read_boxes_json(seq / "boxes" / (std::string(f) + ".json"));
    ASSERT_FALSE(boxes.empty());
    std::int64_t in_boxes = 0, labelled = 0;
    for (const auto& b : boxes) in_boxes += b.points;
    for (std::uint32_t l : labels) labelled += psa::data::instance_of(l) != 0;
    EXPECT_EQ(in_boxes, labelled);
    EXPECT_EQ(cloud.count_nonfinite(), 0u);
  }
  EXPECT_FALSE(fs::exists(out / "sequences" / "00"));
}

// poses.txt is the sensor's pose in the scene: every static object's GT box (raw ids below 252; the moving variants
// are 252-259), moved into the world by its frame's pose, is the same box in every frame that has it.
TEST(SynthCli, StaticObjectsStayPutInTheWorldThroughThePoses) {
  TempDir tmp;
  const auto out = tmp / "ds";
  const auto r = run_command(synth("--out " + out.string() + " --sequences 1 --frames 4 --sensor v32 --seed 3"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto frames = psa::data::discover_frames(out);
  const auto poses = psa::data::frame_poses(frames, true);
  ASSERT_EQ(poses.size(), 4u);
  EXPECT_GT((poses[3]->translation() - poses[0]->translation()).norm(), 1.0);  // the sensor drives
  std::map<std::int64_t, std::pair<Eigen::Vector3d, double>> first_seen;  // instance -> world centre, yaw
  std::size_t compared = 0, moving_moved = 0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const auto boxes = psa::data::read_boxes_json(out / "sequences" / "00" / "boxes" / (frames[f].points.stem().string() + ".json"));
    const Eigen::Isometry3d& pose = *poses[f];
    for (const auto& b : boxes) {
      const Eigen::Vector3d centre = pose * Eigen::Vector3d(b.box.cx, b.box.cy, b.box.cz);
      const Eigen::Vector3d heading = pose.linear() * Eigen::Vector3d(std::cos(b.box.yaw), std::sin(b.box.yaw), 0);
      const double yaw = std::atan2(heading.y(), heading.x());
      const auto [it, inserted] = first_seen.emplace(b.instance, std::make_pair(centre, yaw));
      if (inserted) continue;
      if (b.label >= 252) {
        moving_moved += (centre - it->second.first).norm() > 0.05;
        continue;
      }
      ++compared;
      EXPECT_LT((centre - it->second.first).norm(), 1e-6) << "instance " << b.instance << " frame " << f;
      EXPECT_LT(std::abs(std::remainder(yaw - it->second.second, 2 * M_PI)), 1e-6) << "instance " << b.instance;
    }
  }
  EXPECT_GT(compared, 20u);
  std::printf("static boxes compared across frames: %zu; moving objects that moved: %zu\n", compared, moving_moved);
}

TEST(SynthCli, BadArgumentsGiveClearErrors) {
  TempDir tmp;
  auto r = run_command(synth("--out " + (tmp / "x").string() + " --sensor hdl16"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown sensor 'hdl16'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("v64"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp / "x"));

  r = run_command(synth("--out " + (tmp / "x").string() + " --frames 0"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--frames must be at least 1, got 0"), std::string::npos) << r.err;

  r = run_command(synth("--out " + (tmp / "x").string() + " --sequences 0"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--sequences must be at least 1"), std::string::npos) << r.err;

  r = run_command(synth("--frames 2"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--out is required"), std::string::npos) << r.err;

  // A path below a regular file can never be created, not even by root.
  psa::test::write_bytes(tmp / "file", "x");
  r = run_command(synth("--out " + (tmp / "file" / "ds").string() + " --frames 1 --sensor v32"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot create output folder"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find((tmp / "file").string()), std::string::npos) << r.err;

  r = run_command(synth("--out " + (tmp / "x").string() + " --set scene.no_such_key=1"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("scene.max_slope"), std::string::npos) << r.err;  // lists the valid keys

  r = run_command(synth("--out " + (tmp / "x").string() + " --set scene.max_slope=0.9"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("scene.max_slope"), std::string::npos) << r.err;
}

TEST(SynthCli, ListsSensorsAndParams) {
  auto r = run_command(tool("psa-synth") + " --list-sensors");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* n : {"v32", "v64", "o64", "nusc32", "o128"}) EXPECT_NE(r.out.find(n), std::string::npos) << n;
  r = run_command(tool("psa-synth") + " --list-params");
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("parked_fill"), std::string::npos);
  EXPECT_NE(r.out.find("reflection_rate"), std::string::npos);
}

TEST(SynthCli, ConfigOverridesChangeTheScene) {
  TempDir tmp;
  const std::string base = " --sequences 1 --frames 1 --sensor v32 --seed 2";
  ASSERT_EQ(run_command(synth("--out " + (tmp / "a").string() + base)).exit_code, 0);
  ASSERT_EQ(run_command(synth("--out " + (tmp / "b").string() + base + " --set scene.parked_fill=0")).exit_code, 0);
  EXPECT_NE(tree_hash(tmp / "a"), tree_hash(tmp / "b"));
  const auto meta = nlohmann::json::parse(psa::test::read_bytes(tmp / "b" / "sequences" / "00" / "meta.json"));
  EXPECT_EQ(meta["scene_params"]["parked_fill"], 0.0);
}
