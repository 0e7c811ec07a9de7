#pragma once
// Helpers shared by the psa_data tests.
#include <gtest/gtest.h>

#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "expect_error.hpp"
#include "psa/common/error.hpp"
#include "psa/common/point_cloud.hpp"

namespace psa::test {

// A small cloud whose values differ per point and channel, so swapped or shifted channels show up.
inline PointCloud numbered_cloud(std::size_t n) {
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    const float f = static_cast<float>(i);
    c.push_back(f + 0.25f, -2.0f * f, 0.5f * f - 1.0f, 0.01f * f);
  }
  return c;
}

// Raw little-endian bytes of a float array.
inline std::string float_bytes(const std::vector<float>& v) {
  std::string s(v.size() * sizeof(float), '\0');
  if (!v.empty()) std::memcpy(s.data(), v.data(), s.size());
  return s;
}

inline void expect_same_points(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.x[i], b.x[i]) << i;
    EXPECT_EQ(a.y[i], b.y[i]) << i;
    EXPECT_EQ(a.z[i], b.z[i]) << i;
    EXPECT_EQ(a.intensity[i], b.intensity[i]) << i;
  }
}

}  // namespace psa::test
