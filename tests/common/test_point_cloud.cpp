#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "psa/common/error.hpp"
#include "psa/common/point_cloud.hpp"

TEST(PointCloud, PushBackAndSize) {
  psa::PointCloud c;
  EXPECT_TRUE(c.empty());
  c.push_back(1, 2, 3, 0.5f);
  c.push_back(4, 5, 6, 0.25f);
  EXPECT_EQ(c.size(), 2u);
  EXPECT_FALSE(c.has_ring());
  EXPECT_NO_THROW(c.check_consistent());
}

TEST(PointCloud, CountsNonFinite) {
  psa::PointCloud c;
  c.push_back(0, 0, 0, 0);
  c.push_back(std::numeric_limits<float>::quiet_NaN(), 0, 0, 0);
  c.push_back(0, std::numeric_limits<float>::infinity(), 0, 0);
  c.push_back(0, 0, 0, -std::numeric_limits<float>::infinity());
  EXPECT_EQ(c.count_nonfinite(), 3u);
  EXPECT_TRUE(c.is_finite(0));
  EXPECT_FALSE(c.is_finite(3));
}

TEST(PointCloud, InconsistentChannelsNamed) {
  psa::PointCloud c;
  c.push_back(0, 0, 0, 0);
  c.ring = {1, 2};
  try {
    c.check_consistent();
    FAIL() << "expected an error";
  } catch (const psa::Error& e) {
    EXPECT_STREQ(e.what(), "ring has 2 entries, cloud has 1 points");
  }
}

TEST(PointCloud, ResizeKeepsOptionalChannelsInStep) {
  psa::PointCloud c;
  c.push_back(0, 0, 0, 0);
  c.ring = {3};
  c.resize(5);
  EXPECT_EQ(c.ring.size(), 5u);
  EXPECT_TRUE(c.time.empty());
  c.clear();
  EXPECT_TRUE(c.empty());
  EXPECT_FALSE(c.has_ring());
}
