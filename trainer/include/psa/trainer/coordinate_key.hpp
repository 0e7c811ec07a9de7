#pragma once
// Packing of integer voxel coordinates (batch, x, y, z) into one 64-bit key, the currency of every lookup in
// the engine (hash tables on the CPU, sorted keys + binary search on any device). Field widths are sized from
// the actual bounds of a coordinate set, with each column stored relative to its minimum, so coordinates far
// from the origin or negative cost nothing; only the span of a set is limited (62 bits in all).
#include <array>
#include <cstdint>

namespace psa::trainer {

// Column order of a coordinate row everywhere in the engine.
inline constexpr int kCoordinateColumns = 4;  // batch, x, y, z

// Inclusive per-column range of a coordinate set.
struct CoordinateBounds {
  std::array<std::int64_t, kCoordinateColumns> min{};  // smallest value per column (batch, x, y, z)
  std::array<std::int64_t, kCoordinateColumns> max{};  // largest value per column
  bool empty = true;                                   // true until a row is included

  void include(const std::int32_t* row);
  // Bounds of `count` rows of kCoordinateColumns int32 values.
  static CoordinateBounds of_rows(const std::int32_t* rows, std::int64_t count);
};

// key = sum_i (c_i - origin_i) * multiplier_i with batch in the highest bits and z in the lowest, so ascending
// keys order rows by (batch, x, y, z). Keys are non-negative.
class KeyPacking {
 public:
  // Packs the single coordinate (0, 0, 0, 0): what an empty set gets.
  KeyPacking();
  // Throws psa::Error with the spans when they need more than 62 bits together.
  explicit KeyPacking(const CoordinateBounds& bounds);

  // True when every column lies inside the bounds the packing was made for (only then is pack() valid).
  bool contains(const std::int64_t* c) const {
    for (int i = 0; i < kCoordinateColumns; ++i)
      if (c[i] < origin_[i] || c[i] - origin_[i] >= span_[i]) return false;
    return true;
  }
  std::int64_t pack(const std::int64_t* c) const {
    std::int64_t key = 0;
    for (int i = 0; i < kCoordinateColumns; ++i) key += (c[i] - origin_[i]) * multiplier_[i];
    return key;
  }
  void unpack(std::int64_t key, std::int32_t* out) const {
    for (int i = 0; i < kCoordinateColumns; ++i)
      out[i] = static_cast<std::int32_t>((key / multiplier_[i]) % span_[i] + origin_[i]);
  }

  const std::array<std::int64_t, kCoordinateColumns>& origin() const { return origin_; }
  // Number of representable values per column (a power of two).
  const std::array<std::int64_t, kCoordinateColumns>& span() const { return span_; }
  // 2^shift of each column's field.
  const std::array<std::int64_t, kCoordinateColumns>& multiplier() const { return multiplier_; }
  int total_bits() const { return total_bits_; }

 private:
  std::array<std::int64_t, kCoordinateColumns> origin_{};
  std::array<std::int64_t, kCoordinateColumns> span_{};
  std::array<std::int64_t, kCoordinateColumns> multiplier_{};
  int total_bits_ = 0;
};

}  // namespace psa::trainer
