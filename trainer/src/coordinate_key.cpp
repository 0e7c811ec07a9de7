#include "psa/trainer/coordinate_key.hpp"

#include <algorithm>
#include <bit>
#include <string>

#include "psa/common/error.hpp"

namespace psa::trainer {

void CoordinateBounds::include(const std::int32_t* row) {
  for (int i = 0; i < kCoordinateColumns; ++i) {
    if (empty || row[i] < min[i]) min[i] = row[i];
    if (empty || row[i] > max[i]) max[i] = row[i];
  }
  empty = false;
}

CoordinateBounds CoordinateBounds::of_rows(const std::int32_t* rows, std::int64_t count) {
  CoordinateBounds b;
  for (std::int64_t r = 0; r < count; ++r) b.include(rows + r * kCoordinateColumns);
  return b;
}

KeyPacking::KeyPacking() {
  span_.fill(1);
  multiplier_.fill(1);
}

KeyPacking::KeyPacking(const CoordinateBounds& bounds) {
  if (bounds.empty) {
    *this = KeyPacking();
    return;
  }
  std::array<int, kCoordinateColumns> bits{};
  for (int i = 0; i < kCoordinateColumns; ++i) {
    origin_[i] = bounds.min[i];
    const auto extent = static_cast<std::uint64_t>(bounds.max[i] - bounds.min[i]) + 1;
    bits[i] = static_cast<int>(std::bit_width(extent - 1));
    span_[i] = std::int64_t{1} << bits[i];
    total_bits_ += bits[i];
  }
  if (total_bits_ > 62) {
    std::string spans;
    for (int i = 0; i < kCoordinateColumns; ++i)
      spans += (i ? ", " : "") + std::to_string(bounds.max[i] - bounds.min[i] + 1);
    throw Error("coordinate spans (batch, x, y, z) = (" + spans + ") need " + std::to_string(total_bits_) +
                " bits, more than the 62 a coordinate key holds");
  }
  // z in the lowest bits, batch in the highest.
  std::int64_t m = 1;
  for (int i = kCoordinateColumns - 1; i >= 0; --i) {
    multiplier_[i] = m;
    m <<= bits[i];
  }
}

}  // namespace psa::trainer
