// Patchwork++ on the real SemanticKITTI frames against the reference implementation's outputs
// (../shared/reference/oracle): F1 under both protocols must be at least the reference's minus 0.005.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/data/kitti.hpp"
#include "psa/preprocess/ground/ground_eval.hpp"
#include "psa/preprocess/ground/patchworkpp.hpp"
#include "test_support.hpp"

namespace {
nlohmann::json oracle_entry(const std::string& frame) {
  auto dir = psa::test::shared_dir();
  if (!dir) return {};
  std::ifstream f(*dir / "reference/oracle/patchwork_results.jsonl");
  for (std::string line; std::getline(f, line);) {
    if (line.empty()) continue;
    auto j = nlohmann::json::parse(line);
    if (j["frame"] == frame) return j;
  }
  return {};
}
}  // namespace

class GroundReal : public ::testing::TestWithParam<const char*> {};

TEST_P(GroundReal, F1AtLeastReferenceMinusHalfPercent) {
  const std::string name = GetParam();
  PSA_REQUIRE_REAL_FRAME(bin, name + ".bin");
  PSA_REQUIRE_REAL_FRAME(label, name + ".label");
  const auto ref = oracle_entry(name);
  if (ref.is_null()) GTEST_SKIP() << "oracle entry for " << name << " not found";
  const auto cloud = psa::data::read_kitti_bin(bin);
  const auto labels = psa::data::read_semantickitti_labels(label, cloud.size());
  psa::preprocess::PatchworkPP pw;  // upstream defaults, fresh object: what the oracle ran
  const auto seg = pw.estimate(cloud);
  std::vector<std::uint8_t> est(cloud.size(), 0);
  for (auto i : seg.ground) est[i] = 1;
  const auto s = psa::preprocess::score_ground(est, labels, cloud.z);
  const double ref_strict = ref["eval"]["strict"]["F1"], ref_pw = ref["eval"]["patchwork"]["F1"];
  EXPECT_GE(s.strict.f1(), ref_strict - 0.005);
  EXPECT_GE(s.patchwork.f1(), ref_pw - 0.005);
  // The reference's ground indices: report and bound the agreement.
  const auto gfile = *psa::test::shared_dir() / "reference/oracle" / (name + ".ground.i32");
  std::vector<std::uint8_t> refmask(cloud.size(), 0);
  const std::string bytes = psa::read_file(gfile);
  for (std::size_t k = 0; k + 4 <= bytes.size(); k += 4) {
    std::int32_t idx;
    std::memcpy(&idx, bytes.data() + k, 4);
    ASSERT_GE(idx, 0);
    ASSERT_LT(static_cast<std::size_t>(idx), cloud.size());
    refmask[idx] = 1;
  }
  const double agree = psa::preprocess::mask_agreement(est, refmask);
  RecordProperty("agreement", std::to_string(agree));
  EXPECT_GT(agree, 0.99);
}

INSTANTIATE_TEST_SUITE_P(SemanticKitti, GroundReal,
                         ::testing::Values("semkitti_00_000000", "semkitti_00_000001", "semkitti_00_000002"));
