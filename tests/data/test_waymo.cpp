#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "data_test_helpers.hpp"
#include "psa/data/npy.hpp"
#include "psa/data/waymo.hpp"
#include "test_support.hpp"

namespace {
using psa::test::TempDir;

TEST(WaymoNpy, RoundTripAllSixColumns) {
  TempDir tmp;
  psa::data::WaymoPoints w;
  w.cloud = psa::test::numbered_cloud(9);
  for (std::size_t i = 0; i < 9; ++i) {
    w.elongation.push_back(0.1f * static_cast<float>(i));
    w.nlz_flag.push_back(i == 4 ? 1.0f : -1.0f);
  }
  psa::data::write_waymo_npy(tmp / "0000.npy", w);
  const auto r = psa::data::read_waymo_npy(tmp / "0000.npy");
  psa::test::expect_same_points(w.cloud, r.cloud);
  EXPECT_EQ(r.elongation, w.elongation);
  EXPECT_EQ(r.nlz_flag, w.nlz_flag);
  EXPECT_TRUE(psa::data::in_no_label_zone(r.nlz_flag[4]));
  EXPECT_FALSE(psa::data::in_no_label_zone(r.nlz_flag[3]));
}

TEST(WaymoNpy, DoubleInputIsConverted) {
  TempDir tmp;
  const std::vector<double> v = {1.5, 2.5, 3.5, 0.25, 0.0, -1.0};
  psa::data::write_npy(tmp / "d.npy", psa::data::make_npy(v, {1, 6}));
  const auto r = psa::data::read_waymo_npy(tmp / "d.npy");
  ASSERT_EQ(r.cloud.size(), 1u);
  EXPECT_EQ(r.cloud.z[0], 3.5f);
  EXPECT_EQ(r.cloud.intensity[0], 0.25f);
}

TEST(WaymoNpy, EmptyOnePointAndNonFinite) {
  TempDir tmp;
  psa::data::write_npy(tmp / "e.npy", psa::data::make_npy(std::vector<float>{}, {0, 6}));
  EXPECT_TRUE(psa::data::read_waymo_npy(tmp / "e.npy").cloud.empty());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  psa::data::write_npy(tmp / "n.npy", psa::data::make_npy(std::vector<float>{nan, 1, 2, 3, 0, -1}, {1, 6}));
  const auto r = psa::data::read_waymo_npy(tmp / "n.npy");
  ASSERT_EQ(r.cloud.size(), 1u);
  EXPECT_TRUE(std::isnan(r.cloud.x[0]));
  EXPECT_EQ(r.cloud.count_nonfinite(), 1u);
}

TEST(WaymoNpy, WrongShapeOrDtypeNamesIt) {
  TempDir tmp;
  psa::data::write_npy(tmp / "s.npy", psa::data::make_npy(std::vector<float>(8, 0), {2, 4}));
  psa::test::expect_psa_error([&] { psa::data::read_waymo_npy(tmp / "s.npy"); }, {"s.npy", "(N, 6)", "(2, 4)"});
  psa::data::write_npy(tmp / "1d.npy", psa::data::make_npy(std::vector<float>(6, 0), {6}));
  psa::test::expect_psa_error([&] { psa::data::read_waymo_npy(tmp / "1d.npy"); }, {"(6,)"});
  const bool flags[6] = {true, false, true, false, true, false};
  psa::data::write_npy(tmp / "b.npy",
                       psa::data::make_npy_raw({psa::data::NpyKind::boolean, 1, false}, {1, 6}, flags, 6));
  psa::test::expect_psa_error([&] { psa::data::read_waymo_npy(tmp / "b.npy"); }, {"b.npy", "|b1"});
}

TEST(WaymoLabels, ReadsIntegerLabelsAndChecksCount) {
  TempDir tmp;
  psa::data::write_npy(tmp / "l.npy", psa::data::make_npy(std::vector<std::int64_t>{0, 1, 22, 18}, {4}));
  EXPECT_EQ(psa::data::read_waymo_labels(tmp / "l.npy", 4), (std::vector<std::uint16_t>{0, 1, 22, 18}));
  psa::test::expect_psa_error([&] { psa::data::read_waymo_labels(tmp / "l.npy", 5); },
                              {"l.npy", "labels has 4 entries, cloud has 5 points"});
  psa::data::write_npy(tmp / "c.npy", psa::data::make_npy(std::vector<std::int32_t>{3, 4}, {2, 1}));
  EXPECT_EQ(psa::data::read_waymo_labels(tmp / "c.npy"), (std::vector<std::uint16_t>{3, 4}));
  psa::data::write_npy(tmp / "neg.npy", psa::data::make_npy(std::vector<std::int32_t>{3, -4}, {2}));
  psa::test::expect_psa_error([&] { psa::data::read_waymo_labels(tmp / "neg.npy"); }, {"label -4 of point 1"});
  psa::data::write_npy(tmp / "2d.npy", psa::data::make_npy(std::vector<std::int32_t>{1, 2, 3, 4}, {2, 2}));
  psa::test::expect_psa_error([&] { psa::data::read_waymo_labels(tmp / "2d.npy"); }, {"(2, 2)"});
}

}  // namespace
