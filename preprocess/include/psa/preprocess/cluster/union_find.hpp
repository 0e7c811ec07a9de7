#pragma once
// Disjoint sets with path halving and union by size.
#include <cstdint>
#include <numeric>
#include <vector>

namespace psa::preprocess {

class UnionFind {
 public:
  explicit UnionFind(std::uint32_t n) : parent_(n), size_(n, 1) { std::iota(parent_.begin(), parent_.end(), 0u); }
  std::uint32_t find(std::uint32_t a) {
    while (parent_[a] != a) {
      parent_[a] = parent_[parent_[a]];
      a = parent_[a];
    }
    return a;
  }
  // Returns false if a and b were already in one set.
  bool unite(std::uint32_t a, std::uint32_t b) {
    a = find(a), b = find(b);
    if (a == b) return false;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
    return true;
  }
  std::uint32_t size_of(std::uint32_t a) { return size_[find(a)]; }

 private:
  std::vector<std::uint32_t> parent_, size_;
};

}  // namespace psa::preprocess
