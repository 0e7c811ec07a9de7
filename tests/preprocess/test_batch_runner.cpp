// run_batch: the summary it keeps (counts, failures in id order, per-key values) for any --jobs and shard split.
#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "psa/common/error.hpp"
#include "psa/preprocess/batch/batch_runner.hpp"

namespace pp = psa::preprocess;

namespace {
std::vector<psa::data::FrameRef> make_frames(int sequences, int per_sequence) {
  std::vector<psa::data::FrameRef> frames;
  for (int s = 0; s < sequences; ++s)
    for (int f = 0; f < per_sequence; ++f) {
      char id[32];
      std::snprintf(id, sizeof id, "%02d/%06d", s, f);
      frames.push_back({id, std::string("/nonexistent/") + id + ".bin", {}, {}, {}});
    }
  return frames;
}

// Frame k: fails when k % 7 == 3 (with psa::Error) or k % 11 == 5 (with std::runtime_error), is skipped when
// k % 5 == 0, else done with ms {"read": k, "work": 2k} and stats {"clusters": k % 13, "label": "text"}.
pp::FrameOutcome outcome_of(const psa::data::FrameRef& f) {
  const int k = std::stoi(f.id.substr(0, 2)) * 1000 + std::stoi(f.id.substr(3));
  if (k % 7 == 3) throw psa::Error("frame " + f.id + " is broken");
  if (k % 11 == 5) throw std::runtime_error("odd failure");
  pp::FrameOutcome o;
  o.stats["clusters"] = k % 13;
  o.stats["label"] = "text";  // not a number: left out of the statistics
  if (k % 5 == 0) {
    o.status = pp::FrameStatus::skipped;
    return o;
  }
  o.ms["read"] = k;
  o.ms["work"] = 2.0 * k;
  return o;
}
}  // namespace

TEST(BatchRunner, SummaryIsTheSameForAnyJobCount) {
  const auto frames = make_frames(3, 40);
  nlohmann::json first;
  for (int jobs : {1, 2, 5}) {
    pp::BatchOptions opt;
    opt.jobs = jobs;
    opt.progress = psa::ProgressMode::silent;
    const auto report = pp::run_batch(frames, opt, [](const psa::data::FrameRef& f, int) { return outcome_of(f); });
    EXPECT_EQ(report.frames, frames.size());
    EXPECT_EQ(report.done + report.skipped + report.failed, frames.size());
    // Failures come back in id order with the frame named, whichever worker hit them.
    ASSERT_EQ(report.failures.size(), report.failed);
    for (std::size_t i = 1; i < report.failures.size(); ++i) EXPECT_LT(report.failures[i - 1].id, report.failures[i].id);
    for (const auto& f : report.failures) EXPECT_NE(f.error.find(f.id), std::string::npos) << f.error;
    ASSERT_EQ(report.ms_values.at("read").size(), report.done);
    ASSERT_EQ(report.stat_values.at("clusters").size(), report.done + report.skipped);
    EXPECT_EQ(report.stat_values.count("label"), 0u);
    auto j = report.to_json();
    j.erase("wall_s"), j.erase("frames_per_s");
    if (jobs == 1) {
      first = j;
      EXPECT_EQ(j["failed_frames"].size(), report.failed);
      EXPECT_DOUBLE_EQ(j["ms"]["work"]["total"].get<double>(), 2 * j["ms"]["read"]["total"].get<double>());
    } else {
      EXPECT_EQ(j, first) << "jobs " << jobs;
    }
    const std::string text = report.to_text();
    EXPECT_NE(text.find("FAILED 00/000003"), std::string::npos) << text;
  }
}

TEST(BatchRunner, ShardsCoverEveryFrameOnceAndSequentialUnitsStayTogether) {
  const auto frames = make_frames(6, 9);
  for (bool sequential : {false, true}) {
    std::multiset<std::string> seen;
    std::mutex m;
    for (std::uint32_t i = 0; i < 4; ++i) {
      pp::BatchOptions opt;
      opt.jobs = 3;
      opt.progress = psa::ProgressMode::silent;
      opt.sequential_units = sequential;
      opt.shard = pp::Shard::parse(std::to_string(i) + "/4");
      std::set<std::string> sequences_here;
      const auto report = pp::run_batch(frames, opt, [&](const psa::data::FrameRef& f, int) {
        std::lock_guard<std::mutex> lock(m);
        seen.insert(f.id);
        sequences_here.insert(pp::sequence_of(f.id));
        return pp::FrameOutcome{};
      });
      EXPECT_EQ(report.total_in_dataset, frames.size());
      if (sequential) EXPECT_EQ(report.frames, 9 * sequences_here.size());
    }
    ASSERT_EQ(seen.size(), frames.size());
    for (const auto& f : frames) EXPECT_EQ(seen.count(f.id), 1u) << f.id;
  }
}

TEST(BatchRunner, EmptyFrameListAndBadShard) {
  pp::BatchOptions opt;
  opt.progress = psa::ProgressMode::silent;
  const auto report = pp::run_batch({}, opt, [](const psa::data::FrameRef&, int) { return pp::FrameOutcome{}; });
  EXPECT_EQ(report.frames, 0u);
  EXPECT_EQ(report.to_json()["failed_frames"].size(), 0u);
  EXPECT_THROW(pp::Shard::parse("4/4"), psa::UsageError);
  EXPECT_THROW(pp::Shard::parse("x"), psa::UsageError);
}
