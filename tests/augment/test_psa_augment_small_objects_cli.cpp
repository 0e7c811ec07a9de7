// psa-augment --small-objects end to end on a psa-synth frame clustered and boxed by the tools: objects are pasted,
// the same seed gives the same bytes, person-sized boxes survive into the views more often, and bad keys exit 2.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace fs = std::filesystem;
using psa::test::run_command;
using psa::test::tool;

TEST(PsaAugmentSmallObjects, PastesReproduciblyAndKeepsMoreSmallBoxes) {
  psa::test::TempDir dir;
  const fs::path data = dir / "ds", clusters = dir / "clu", boxes = dir / "box";
  ASSERT_EQ(run_command(tool("psa-synth") + " -q --out " + data.string() + " --sequences 1 --frames 3 --sensor v64 --seed 7300").exit_code, 0);
  ASSERT_EQ(run_command(tool("psa-cluster") + " -q " + data.string() + " --out " + clusters.string()).exit_code, 0);
  ASSERT_EQ(run_command(tool("psa-fitboxes") + " -q " + data.string() + " --clusters " + clusters.string() + " --out " + boxes.string()).exit_code, 0);
  std::size_t with = 0, without = 0, pasted = 0;
  for (const char* id : {"000000", "000001", "000002"}) {
    const std::string base = tool("psa-augment") + " -q " + (data / "sequences/00/velodyne" / (std::string(id) + ".bin")).string() + " --clusters " +
                             (clusters / "00" / (std::string(id) + ".clu")).string() + " --boxes " + (boxes / "00" / (std::string(id) + ".box")).string() +
                             " --seed 1";
    const auto plain = run_command(base + " -o " + (dir / "plain").string());
    const auto on = run_command(base + " --small-objects -o " + (dir / "on").string());
    const auto again = run_command(base + " --small-objects -o " + (dir / "again").string());
    ASSERT_EQ(plain.exit_code, 0) << plain.err;
    ASSERT_EQ(on.exit_code, 0) << on.err;
    const auto p = nlohmann::json::parse(plain.out), s = nlohmann::json::parse(on.out);
    EXPECT_EQ(p["pasted_objects"], 0);
    EXPECT_GT(s["small_object_database"].get<int>(), 0) << id;
    pasted += s["pasted_objects"].get<std::size_t>();
    for (const char* view : {"query", "key"}) {
      without += p["views"][view]["small_boxes"].get<std::size_t>();
      with += s["views"][view]["small_boxes"].get<std::size_t>();
    }
    EXPECT_EQ(again.out, on.out);
    EXPECT_EQ(psa::test::read_bytes(dir / "on" / "query_bev.png"), psa::test::read_bytes(dir / "again" / "query_bev.png"));
    EXPECT_EQ(s["views"]["original"], p["views"]["original"]);  // the preview's original is the frame as read
  }
  std::printf("small boxes over 6 views: %zu without, %zu with; %zu objects pasted\n", without, with, pasted);
  EXPECT_GT(pasted, 6u);
  EXPECT_GT(with, without);
  const auto bad = run_command(tool("psa-augment") + " -q " + (data / "sequences/00/velodyne/000000.bin").string() + " -o " + (dir / "x").string() +
                               " --small-objects --set small_object_sampling.max_objects=-1");
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
}
