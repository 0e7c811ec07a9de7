// The JSONL log: appends, torn last lines, truncation back to a checkpoint's step, malformed lines.
#include <gtest/gtest.h>

#include "psa/common/error.hpp"
#include "psa/trainer/train/jsonl_log.hpp"
#include "test_support.hpp"

namespace psa::trainer::train {
namespace {

TEST(JsonlLog, AppendsOneFlushedLinePerRecord) {
  test::TempDir tmp;
  const auto file = tmp / "log.jsonl";
  JsonlLog log(file, std::nullopt);
  log.append({{"step", 1}, {"loss", 2.5}});
  // Flushed: visible before the log is closed.
  EXPECT_EQ(test::read_bytes(file), "{\"loss\":2.5,\"step\":1}\n");
  log.append({{"step", 2}, {"loss", 2.0}});
  const auto records = JsonlLog::read(file);
  ASSERT_EQ(records.size(), 2u);
  EXPECT_EQ(records[1]["loss"].get<double>(), 2.0);
}

TEST(JsonlLog, ANewLogStartsEmpty) {
  test::TempDir tmp;
  test::write_bytes(tmp / "log.jsonl", "{\"step\":9}\n");
  JsonlLog log(tmp / "log.jsonl", std::nullopt);
  EXPECT_TRUE(JsonlLog::read(tmp / "log.jsonl").empty());
}

TEST(JsonlLog, ResumeDropsStepsAfterTheCheckpointAndATornLine) {
  test::TempDir tmp;
  const auto file = tmp / "log.jsonl";
  test::write_bytes(file, "{\"step\":1}\n{\"step\":2}\n{\"event\":\"note\"}\n{\"step\":3}\n{\"step\":4}\n{\"step\":5,\"lo");
  {
    JsonlLog log(file, 3);
    log.append({{"step", 4}, {"again", true}});
  }
  const auto records = JsonlLog::read(file);
  ASSERT_EQ(records.size(), 5u);
  EXPECT_EQ(records[2]["event"], "note");  // lines without a step before the cut are kept
  EXPECT_EQ(records[3]["step"], 3);
  EXPECT_TRUE(records[4]["again"].get<bool>());
}

TEST(JsonlLog, MalformedMiddleLineIsAnErrorWithItsNumber) {
  test::TempDir tmp;
  test::write_bytes(tmp / "log.jsonl", "{\"step\":1}\nnot json\n{\"step\":3}\n");
  try {
    JsonlLog::read(tmp / "log.jsonl");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(JsonlLog::read(tmp / "missing.jsonl"), Error);
}

}  // namespace
}  // namespace psa::trainer::train
