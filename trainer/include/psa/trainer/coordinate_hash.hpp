#pragma once
// Open-addressing hash table from packed coordinate keys to row indices, for the CPU kernel-map builder.
// This is the CPU side of the lookup seam: on other devices the engine uses sorted keys + binary search
// (tensor ops), and a CUDA hash table would slot in beside this one with the same insert/find contract.
#include <cstdint>
#include <vector>

namespace psa::trainer {

class CoordinateHash {
 public:
  // Sized for `expected_keys` at a load factor of at most one half.
  explicit CoordinateHash(std::int64_t expected_keys);

  // Stores key -> row. Returns the row already stored under `key` (leaving it unchanged), or -1 if the key is new.
  std::int64_t insert(std::int64_t key, std::int64_t row);
  // The row stored under `key`, or -1. Safe to call from many threads once inserts are done.
  std::int64_t find(std::int64_t key) const {
    for (std::uint64_t slot = slot_of(key);; slot = (slot + 1) & mask_) {
      const Slot& s = slots_[slot];
      if (s.key == key) return s.row;
      if (s.key == kEmpty) return -1;
    }
  }
  std::int64_t size() const { return size_; }
  std::int64_t capacity() const { return static_cast<std::int64_t>(slots_.size()); }

 private:
  static constexpr std::int64_t kEmpty = -1;  // packed keys are never negative
  struct Slot {
    std::int64_t key = kEmpty;
    std::int64_t row = -1;
  };
  // Fibonacci hashing: the multiply spreads the structured low bits (z) over the high bits we keep.
  std::uint64_t slot_of(std::int64_t key) const {
    return (static_cast<std::uint64_t>(key) * 0x9E3779B97F4A7C15ull) >> shift_;
  }
  std::vector<Slot> slots_;
  std::uint64_t mask_ = 0;
  int shift_ = 0;
  std::int64_t size_ = 0;
};

}  // namespace psa::trainer
