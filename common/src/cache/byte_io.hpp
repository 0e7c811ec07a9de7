#pragma once
// Little-endian encoding of fixed-width fields, independent of the host's byte order, so a cache written
// on one machine reads the same on any other. Private to the cache implementation.
#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>

namespace psa::cache::detail {

class ByteWriter {
 public:
  explicit ByteWriter(std::string& out) : out_(out) {}

  void u32(std::uint32_t v) { put_le(v, 4); }
  void u64(std::uint64_t v) { put_le(v, 8); }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  void bytes(std::string_view s) { out_.append(s); }
  void zeros(std::size_t n) { out_.append(n, '\0'); }
  // Writes `text` into a field of exactly `width` bytes, NUL-padded; the caller checks the length.
  void padded(std::string_view text, std::size_t width) {
    bytes(text.substr(0, width));
    if (text.size() < width) zeros(width - text.size());
  }

  void i32_array(std::span<const std::int32_t> values) {
    if constexpr (std::endian::native == std::endian::little) {
      // The bulk arrays are the bulk of every cache; one copy instead of a loop keeps writes I/O-bound.
      out_.append(reinterpret_cast<const char*>(values.data()), values.size_bytes());
    } else {
      for (std::int32_t v : values) i32(v);
    }
  }
  void u64_array(std::span<const std::uint64_t> values) {
    if constexpr (std::endian::native == std::endian::little) {
      out_.append(reinterpret_cast<const char*>(values.data()), values.size_bytes());
    } else {
      for (std::uint64_t v : values) u64(v);
    }
  }

  std::size_t size() const { return out_.size(); }

 private:
  void put_le(std::uint64_t v, int width) {
    for (int i = 0; i < width; ++i) out_.push_back(static_cast<char>((v >> (8 * i)) & 0xFFu));
  }
  std::string& out_;
};

// Reads from a buffer whose length the caller has already checked against the layout; reading past the
// end is a programming error, so it is guarded by the caller's size checks rather than here.
class ByteReader {
 public:
  explicit ByteReader(std::string_view in, std::size_t pos = 0) : in_(in), pos_(pos) {}

  std::uint32_t u32() { return static_cast<std::uint32_t>(get_le(4)); }
  std::uint64_t u64() { return get_le(8); }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  double f64() { return std::bit_cast<double>(u64()); }
  std::string_view bytes(std::size_t n) {
    const std::string_view s = in_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  // A NUL-padded fixed-width text field, without the padding.
  std::string padded(std::size_t width) {
    const std::string_view field = bytes(width);
    return std::string(field.substr(0, field.find('\0')));
  }

  void i32_array(std::int32_t* out, std::size_t count) {
    if constexpr (std::endian::native == std::endian::little) {
      if (count) std::memcpy(out, in_.data() + pos_, count * 4);
      pos_ += count * 4;
    } else {
      for (std::size_t i = 0; i < count; ++i) out[i] = i32();
    }
  }
  void u64_array(std::uint64_t* out, std::size_t count) {
    if constexpr (std::endian::native == std::endian::little) {
      if (count) std::memcpy(out, in_.data() + pos_, count * 8);
      pos_ += count * 8;
    } else {
      for (std::size_t i = 0; i < count; ++i) out[i] = u64();
    }
  }

  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return in_.size() - pos_; }

 private:
  std::uint64_t get_le(int width) {
    std::uint64_t v = 0;
    for (int i = 0; i < width; ++i)
      v |= static_cast<std::uint64_t>(static_cast<unsigned char>(in_[pos_ + static_cast<std::size_t>(i)])) << (8 * i);
    pos_ += static_cast<std::size_t>(width);
    return v;
  }
  std::string_view in_;
  std::size_t pos_;
};

}  // namespace psa::cache::detail
