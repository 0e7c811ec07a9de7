#include <gtest/gtest.h>

#include <cmath>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/seg/label_split.hpp"
#include "test_support.hpp"

namespace seg = psa::trainer::seg;

namespace {

std::vector<psa::data::FrameRef> frames(const std::vector<std::pair<std::string, int>>& sequences) {
  std::vector<psa::data::FrameRef> out;
  for (const auto& [seq, count] : sequences)
    for (int i = 0; i < count; ++i) {
      char id[32];
      std::snprintf(id, sizeof id, "%s/%06d", seq.c_str(), i);
      psa::data::FrameRef f;
      f.id = id;
      out.push_back(f);
    }
  return out;
}

}  // namespace

TEST(LabelInterval, PaperSplits) {
  EXPECT_EQ(seg::label_interval("semantickitti", 1), 100);
  EXPECT_EQ(seg::label_interval("semantickitti", 5), 20);
  EXPECT_EQ(seg::label_interval("semantickitti", 100), 1);
  EXPECT_EQ(seg::label_interval("nuscenes", 1), 100);
  EXPECT_EQ(seg::label_interval("waymo", 1), 15);
  EXPECT_EQ(seg::label_interval("waymo", 5), 3);
  EXPECT_EQ(seg::label_interval("waymo", 50), 1);  // never below every frame
}

TEST(LabelInterval, RejectsBadPercentAndDataset) {
  EXPECT_THROW(seg::label_interval("semantickitti", 0), psa::UsageError);
  EXPECT_THROW(seg::label_interval("semantickitti", -1), psa::UsageError);
  EXPECT_THROW(seg::label_interval("semantickitti", 100.5), psa::UsageError);
  EXPECT_THROW(seg::label_interval("semantickitti", std::nan("")), psa::UsageError);
  EXPECT_THROW(seg::label_interval("kitti360", 1), psa::UsageError);
}

// The interval restarts in every sequence: 250 + 30 frames at 1 % -> 00/000000, 00/000100, 00/000200, 01/000000.
TEST(LabelSplit, EveryKthFrameOfEachSequence) {
  const auto list = frames({{"00", 250}, {"01", 30}});
  const seg::LabelSplit split = seg::select_label_split(list, {1.0, "semantickitti", 0});
  EXPECT_EQ(split.interval, 100);
  ASSERT_EQ(split.frames.size(), 4u);
  EXPECT_EQ(list[split.frames[0]].id, "00/000000");
  EXPECT_EQ(list[split.frames[1]].id, "00/000100");
  EXPECT_EQ(list[split.frames[2]].id, "00/000200");
  EXPECT_EQ(list[split.frames[3]].id, "01/000000");
  const seg::LabelSplit five = seg::select_label_split(list, {5.0, "semantickitti", 0});
  EXPECT_EQ(five.frames.size(), 13u + 2u);  // 0..240 step 20, and 0, 20
  const seg::LabelSplit explicit_interval = seg::select_label_split(list, {1.0, "semantickitti", 7});
  EXPECT_EQ(explicit_interval.interval, 7);
  EXPECT_EQ(explicit_interval.frames.size(), 36u + 5u);
}

TEST(LabelSplit, EdgeCases) {
  EXPECT_TRUE(seg::select_label_split({}, {}).frames.empty());
  const auto one = frames({{"03", 1}});
  EXPECT_EQ(seg::select_label_split(one, {}).frames.size(), 1u);
  // Flat ids (no sequence) form one sequence.
  std::vector<psa::data::FrameRef> flat(5);
  for (int i = 0; i < 5; ++i) {
    std::string id = "f";
    id += std::to_string(i);  // (GCC 12's -Wrestrict misfires on "f" + std::to_string(i))
    flat[static_cast<std::size_t>(i)].id = id;
  }
  EXPECT_EQ(seg::select_label_split(flat, {1.0, "semantickitti", 2}).frames, (std::vector<std::size_t>{0, 2, 4}));
  EXPECT_THROW(seg::select_label_split(one, {1.0, "semantickitti", -1}), psa::UsageError);
  auto unsorted = frames({{"01", 2}, {"00", 2}});
  EXPECT_THROW(seg::select_label_split(unsorted, {1.0, "semantickitti", 1}), psa::Error);
}

TEST(LabelSplit, SequenceFilterAndNames) {
  const auto list = frames({{"00", 2}, {"08", 3}, {"10", 1}});
  EXPECT_EQ(seg::sequence_name(8), "08");
  EXPECT_EQ(seg::sequence_name(10), "10");
  EXPECT_EQ(seg::sequence_of("08/000001"), "08");
  EXPECT_EQ(seg::sequence_of("flat"), "");
  EXPECT_EQ(seg::filter_sequences(list, {8}).size(), 3u);
  EXPECT_EQ(seg::filter_sequences(list, {0, 10}).size(), 3u);
  EXPECT_EQ(seg::filter_sequences(list, {}).size(), 6u);
  EXPECT_TRUE(seg::filter_sequences(list, {5}).empty());
}

TEST(LabelSplit, TextRoundTrip) {
  const auto list = frames({{"00", 45}});
  const seg::LabelSplitParams params{5.0, "semantickitti", 0};
  const seg::LabelSplit split = seg::select_label_split(list, params);
  const std::string text = seg::label_split_text(list, split, params);
  EXPECT_NE(text.find("# interval 20"), std::string::npos) << text;
  psa::test::TempDir dir;
  psa::write_file_atomic(dir / "split.txt", text);
  EXPECT_EQ(seg::read_label_split_ids(dir / "split.txt"), (std::vector<std::string>{"00/000000", "00/000020", "00/000040"}));
  EXPECT_THROW(seg::read_label_split_ids(dir / "missing.txt"), psa::Error);
}

TEST(LabelSplit, LearningMapFollowsTheConfigurationOrTheFrameFormat) {
  EXPECT_EQ(seg::resolve_learning_map("waymo", {}), "waymo");
  EXPECT_EQ(seg::resolve_learning_map("auto", {}), "semantickitti");
  psa::data::FrameRef kitti_ref;
  kitti_ref.id = "00/000000";
  kitti_ref.points = "sequences/00/velodyne/000000.bin";
  EXPECT_EQ(seg::resolve_learning_map("auto", {kitti_ref}), "semantickitti");
  EXPECT_EQ(seg::resolve_learning_map("nuscenes", {kitti_ref}), "nuscenes");
}
