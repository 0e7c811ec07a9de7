// Replays the seed corpus and the saved crashers of every fuzz target through the same entry points the
// fuzzer calls. A target that throws anything but psa::Error, crashes or trips a sanitizer fails here.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "psa/common/error.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;

namespace {

// Every target the fuzz build has; kept explicit so a target that loses its registration (or its corpus)
// is a test failure, not a silently smaller replay.
const std::vector<std::string> kTargets = {
    "augment_pipeline", "box_cache", "boxes_json", "cluster_cache", "config_yaml", "frame_list",
    "kitti_bin", "kitti_calib", "kitti_label", "kitti_poses", "learning_map", "npy", "nuscenes_lidarseg", "nuscenes_pcd_bin", "pcd",
    "ply", "semantickitti_label", "sensor_table", "side_files", "torch_pickle"};

const fs::path kFuzzDir = PSA_FUZZ_DIR;

std::vector<fs::path> inputs_under(const fs::path& dir) {
  std::vector<fs::path> files;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

class FuzzReplay : public testing::TestWithParam<std::string> {};

}  // namespace

TEST(FuzzHarness, RegistryMatchesTheTargetList) {
  std::vector<std::string> registered;
  for (const auto& [name, body] : psa::fuzz::registered_targets()) registered.push_back(name);
  EXPECT_EQ(registered, kTargets);
  // Every corpus folder belongs to a target (a misspelt folder would otherwise never be replayed).
  for (const auto& root : {kFuzzDir / "corpus", kFuzzDir / "regressions"}) {
    if (!fs::is_directory(root)) continue;
    for (const auto& e : fs::directory_iterator(root)) {
      EXPECT_TRUE(std::count(kTargets.begin(), kTargets.end(), e.path().filename().string()))
          << e.path() << " matches no fuzz target";
    }
  }
}

TEST(FuzzHarness, OnlyPsaErrorCountsAsCleanRejection) {
  EXPECT_NO_THROW(psa::fuzz::expect_clean_rejection([] { throw psa::Error("malformed"); }));
  EXPECT_THROW(psa::fuzz::expect_clean_rejection([] { throw std::out_of_range("bug"); }), std::out_of_range);
  const auto p = psa::fuzz::write_scratch("probe", std::string("a\0b", 3));
  EXPECT_EQ(psa::test::read_bytes(p), std::string("a\0b", 3));
}

TEST_P(FuzzReplay, SeedsAndRegressionsAreHandled) {
  const auto& targets = psa::fuzz::registered_targets();
  const auto it = targets.find(GetParam());
  ASSERT_NE(it, targets.end()) << GetParam() << " is not registered";
  const auto seeds = inputs_under(kFuzzDir / "corpus" / GetParam());
  EXPECT_GE(seeds.size(), 3u) << "too few seeds in corpus/" << GetParam();
  auto all = seeds;
  for (const auto& p : inputs_under(kFuzzDir / "regressions" / GetParam())) all.push_back(p);
  // Cut-down versions of each seed as well: truncation is the commonest real-world corruption.
  for (const auto& p : all) {
    SCOPED_TRACE(p.string());
    const std::string bytes = psa::test::read_bytes(p);
    for (std::size_t cut : {bytes.size(), bytes.size() / 2, bytes.size() * 9 / 10, std::size_t{1}}) {
      if (cut > bytes.size()) continue;
      try {
        it->second(std::string_view(bytes).substr(0, cut));
      } catch (const std::exception& e) {
        ADD_FAILURE() << p << " (first " << cut << " of " << bytes.size() << " bytes): unexpected exception: "
                      << e.what();
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzReplay, testing::ValuesIn(kTargets),
                         [](const testing::TestParamInfo<std::string>& info) { return info.param; });
