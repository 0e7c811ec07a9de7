#include "psa/preprocess/cluster/rand_index.hpp"

#include <algorithm>
#include <unordered_map>

#include "psa/common/point_cloud.hpp"

namespace psa::preprocess {
namespace {
double comb2(double x) { return x * (x - 1) / 2; }
}  // namespace

double adjusted_rand_index(const std::vector<std::int32_t>& a, const std::vector<std::int32_t>& b) {
  check_per_point_size(b.size(), a.size(), "second labeling");
  const std::size_t n = a.size();
  if (n < 2) return 1.0;
  std::unordered_map<std::int64_t, std::uint64_t> joint;
  std::unordered_map<std::int32_t, std::uint64_t> ca, cb;
  for (std::size_t i = 0; i < n; ++i) {
    ++joint[(static_cast<std::int64_t>(a[i]) << 32) ^ static_cast<std::uint32_t>(b[i])];
    ++ca[a[i]];
    ++cb[b[i]];
  }
  double sum_ij = 0, sum_a = 0, sum_b = 0;
  for (const auto& [k, v] : joint) sum_ij += comb2(double(v));
  for (const auto& [k, v] : ca) sum_a += comb2(double(v));
  for (const auto& [k, v] : cb) sum_b += comb2(double(v));
  const double expected = sum_a * sum_b / comb2(double(n));
  const double max_index = (sum_a + sum_b) / 2;
  if (max_index == expected) return 1.0;  // both labelings trivial (one group, or all singletons)
  return (sum_ij - expected) / (max_index - expected);
}

}  // namespace psa::preprocess
