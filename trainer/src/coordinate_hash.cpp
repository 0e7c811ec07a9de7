#include "psa/trainer/coordinate_hash.hpp"

#include <bit>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

CoordinateHash::CoordinateHash(std::int64_t expected_keys) {
  if (expected_keys < 0) throw Error("hash table sized for " + std::to_string(expected_keys) + " keys");
  const auto capacity = std::bit_ceil(static_cast<std::uint64_t>(expected_keys) * 2 + 2);
  slots_.resize(capacity);
  mask_ = capacity - 1;
  shift_ = 64 - static_cast<int>(std::bit_width(capacity - 1));
}

std::int64_t CoordinateHash::insert(std::int64_t key, std::int64_t row) {
  if (key < 0) throw Error("coordinate key " + std::to_string(key) + " is negative");
  if (2 * (size_ + 1) > capacity()) throw Error("hash table full: " + std::to_string(size_) + " keys");
  for (std::uint64_t slot = slot_of(key);; slot = (slot + 1) & mask_) {
    Slot& s = slots_[slot];
    if (s.key == key) return s.row;
    if (s.key == kEmpty) {
      s.key = key;
      s.row = row;
      ++size_;
      return -1;
    }
  }
}

}  // namespace psa::trainer
