#pragma once
// NumPy .npy arrays (format versions 1.0, 2.0 and 3.0), as Waymo per-frame exports and label files use them.
// The header is parsed properly: magic, version, header length and the Python dict literal with 'descr',
// 'fortran_order' and 'shape'. Anything else is an error naming the file, never a crash.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace psa::data {

enum class NpyKind : char { floating = 'f', signed_int = 'i', unsigned_int = 'u', boolean = 'b' };

struct NpyDtype {
  NpyKind kind = NpyKind::floating;  // element kind, the type letter of the descr
  std::size_t item_size = 4;         // bytes per element, the digits of the descr
  bool big_endian = false;           // '>' byte order; '<', '|' and '=' read as little-endian

  // The numpy descr string, e.g. "<f4" or "|u1".
  std::string descr() const;
  bool operator==(const NpyDtype&) const = default;
};

struct NpyArray {
  NpyDtype dtype;                  // element type
  std::vector<std::size_t> shape;  // dimensions, outermost first; empty for a 0-d array
  bool fortran_order = false;      // payload stored column-major, as the file says
  std::string payload;             // raw element bytes, exactly element_count() * dtype.item_size

  std::size_t element_count() const;
};

// "(124668, 6)", "(3,)" or "()", as numpy prints a shape.
std::string shape_text(const std::vector<std::size_t>& shape);

// Parses a whole .npy file held in memory; `file` names it in error messages.
NpyArray parse_npy(std::string_view bytes, const std::string& file = "");
NpyArray read_npy(const std::filesystem::path& path);

// Version 1.0 (2.0 when the header would not fit in 65535 bytes), header padded to a multiple of 64 bytes.
std::string encode_npy(const NpyArray& array);
// Writes atomically.
void write_npy(const std::filesystem::path& path, const NpyArray& array);

// Element values in row-major (C) order, whatever the stored order. Float and integer dtypes convert to float32;
// integer dtypes (and bool) convert to int64 (uint64 values above INT64_MAX are an error).
std::vector<float> npy_to_float32(const NpyArray& array);
std::vector<std::int64_t> npy_to_int64(const NpyArray& array, const std::string& file = "");

// An array of `count` elements of `dtype` copied from `data`; `shape` must hold exactly `count` elements.
NpyArray make_npy_raw(NpyDtype dtype, std::vector<std::size_t> shape, const void* data, std::size_t count);

// A row-major array of a plain numeric type: float, double or (u)int8/16/32/64 (std::vector<bool> has no
// contiguous storage; build bool arrays with make_npy_raw).
template <class T>
NpyArray make_npy(const std::vector<T>& row_major, std::vector<std::size_t> shape) {
  static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>, "make_npy needs a numeric element type");
  NpyDtype dtype;
  dtype.item_size = sizeof(T);
  if constexpr (std::is_floating_point_v<T>)
    dtype.kind = NpyKind::floating;
  else if constexpr (std::is_signed_v<T>)
    dtype.kind = NpyKind::signed_int;
  else
    dtype.kind = NpyKind::unsigned_int;
  return make_npy_raw(dtype, std::move(shape), row_major.data(), row_major.size());
}

}  // namespace psa::data
