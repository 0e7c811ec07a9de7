#include "psa/data/npy.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include "input_file.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::data {
namespace {

constexpr std::string_view kMagic = "\x93NUMPY";
constexpr std::size_t kHeaderAlignment = 64;  // numpy >= 1.9 pads the header to 64 bytes (NEP 1)

[[noreturn]] void fail(const std::string& file, const std::string& message) { throw Error(message, {file, ""}); }

// One value of the header dict. The dict only ever needs strings, booleans and tuples of ints; anything else
// is recorded as `other` so the caller can say which key had an unexpected value.
struct HeaderValue {
  enum class Kind { string, boolean, tuple, list, other } kind = Kind::other;
  std::string text;               // string value, or the raw text of an unsupported value
  bool flag = false;              // boolean value
  std::vector<std::size_t> dims;  // tuple value
};

// Recursive-descent reader for the restricted Python literal numpy writes, e.g.
// {'descr': '<f4', 'fortran_order': False, 'shape': (124668, 6), }
class HeaderParser {
 public:
  HeaderParser(std::string_view text, const std::string& file) : s_(text), file_(file) {}

  std::vector<std::pair<std::string, HeaderValue>> parse_dict() {
    std::vector<std::pair<std::string, HeaderValue>> entries;
    skip_space();
    expect('{');
    for (;;) {
      skip_space();
      if (peek() == '}') {
        ++pos_;
        break;
      }
      if (peek() != '\'' && peek() != '"') error("expected a quoted key");
      std::string key = parse_string();
      skip_space();
      expect(':');
      skip_space();
      entries.emplace_back(std::move(key), parse_value());
      skip_space();
      if (peek() == ',') {
        ++pos_;
      } else if (peek() != '}') {
        error("expected ',' or '}'");
      }
    }
    skip_space();
    if (pos_ != s_.size()) error("unexpected text after the dict");
    return entries;
  }

 private:
  char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  void skip_space() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  void expect(char c) {
    if (peek() != c) error(std::string("expected '") + c + "'");
    ++pos_;
  }
  [[noreturn]] void error(const std::string& what) const {
    fail(file_, "malformed .npy header dict at character " + std::to_string(pos_) + ": " + what + " in \"" +
                    std::string(s_) + "\"");
  }

  std::string parse_string() {
    const char quote = s_[pos_++];
    std::string out;
    while (pos_ < s_.size() && s_[pos_] != quote) {
      if (s_[pos_] == '\\' && pos_ + 1 < s_.size()) ++pos_;
      out.push_back(s_[pos_++]);
    }
    if (pos_ >= s_.size()) error("unterminated string");
    ++pos_;
    return out;
  }

  // Skips a bracketed value, keeping its text (structured dtypes are lists of tuples).
  std::string skip_bracketed() {
    const std::size_t start = pos_;
    int depth = 0;
    while (pos_ < s_.size()) {
      const char c = s_[pos_++];
      if (c == '\'' || c == '"') {
        --pos_;
        parse_string();
        continue;
      }
      if (c == '(' || c == '[' || c == '{') ++depth;
      if (c == ')' || c == ']' || c == '}') --depth;
      if (depth == 0) return std::string(s_.substr(start, pos_ - start));
    }
    error("unbalanced brackets");
  }

  std::size_t parse_dimension() {
    const std::size_t start = pos_;
    std::size_t value = 0;
    while (std::isdigit(static_cast<unsigned char>(peek()))) {
      const auto digit = static_cast<std::size_t>(s_[pos_++] - '0');
      if (value > (std::numeric_limits<std::size_t>::max() - digit) / 10) error("dimension too large");
      value = value * 10 + digit;
    }
    if (pos_ == start) error("expected a non-negative integer dimension");
    if (peek() == 'L') ++pos_;  // Python 2 long suffix, still found in old files
    return value;
  }

  HeaderValue parse_value() {
    HeaderValue v;
    const char c = peek();
    if (c == '\'' || c == '"') {
      v.kind = HeaderValue::Kind::string;
      v.text = parse_string();
    } else if (c == '(') {
      // Only a tuple of integers is valid here; a tuple of anything else fails in parse_dimension.
      v.kind = HeaderValue::Kind::tuple;
      ++pos_;
      for (;;) {
        skip_space();
        if (peek() == ')') {
          ++pos_;
          break;
        }
        v.dims.push_back(parse_dimension());
        skip_space();
        if (peek() == ',') {
          ++pos_;
        } else if (peek() != ')') {
          error("expected ',' or ')' in the shape tuple");
        }
      }
    } else if (c == '[' || c == '{') {
      v.kind = HeaderValue::Kind::list;
      v.text = skip_bracketed();
    } else {
      const std::size_t start = pos_;
      while (std::isalnum(static_cast<unsigned char>(peek())) || peek() == '_' || peek() == '-' || peek() == '.')
        ++pos_;
      v.text = std::string(s_.substr(start, pos_ - start));
      if (v.text.empty()) error("expected a value");
      if (v.text == "True" || v.text == "False") {
        v.kind = HeaderValue::Kind::boolean;
        v.flag = v.text == "True";
      }
    }
    return v;
  }

  std::string_view s_;
  const std::string& file_;
  std::size_t pos_ = 0;
};

NpyDtype parse_descr(const std::string& descr, const std::string& file) {
  const std::string supported = "supported: float <f2/<f4/<f8, signed <i1..<i8, unsigned <u1..<u8, bool |b1";
  std::string_view d = descr;
  NpyDtype t;
  if (!d.empty() && (d[0] == '<' || d[0] == '>' || d[0] == '|' || d[0] == '=')) {
    t.big_endian = d[0] == '>';
    d.remove_prefix(1);
  }
  if (d.size() < 2) fail(file, "unsupported dtype '" + descr + "' (" + supported + ")");
  const char kind = d[0];
  std::size_t size = 0;
  for (char c : d.substr(1)) {
    if (!std::isdigit(static_cast<unsigned char>(c)) || size > 64)
      fail(file, "unsupported dtype '" + descr + "' (" + supported + ")");
    size = size * 10 + static_cast<std::size_t>(c - '0');
  }
  t.item_size = size;
  bool ok = false;
  switch (kind) {
    case 'f':
      t.kind = NpyKind::floating;
      ok = size == 2 || size == 4 || size == 8;
      break;
    case 'i':
      t.kind = NpyKind::signed_int;
      ok = size == 1 || size == 2 || size == 4 || size == 8;
      break;
    case 'u':
      t.kind = NpyKind::unsigned_int;
      ok = size == 1 || size == 2 || size == 4 || size == 8;
      break;
    case 'b':
      t.kind = NpyKind::boolean;
      ok = size == 1;
      break;
    default:
      break;
  }
  if (!ok) fail(file, "unsupported dtype '" + descr + "' (" + supported + ")");
  // One-byte items have no byte order ('>i1' and '|i1' are the same type); one spelling keeps dtypes comparable.
  if (t.item_size == 1) t.big_endian = false;
  return t;
}

std::size_t checked_element_count(const std::vector<std::size_t>& shape, const std::string& file) {
  std::size_t n = 1;
  for (std::size_t d : shape) {
    if (d != 0 && n > std::numeric_limits<std::size_t>::max() / d)
      fail(file, "shape " + shape_text(shape) + " is too large");
    n *= d;
  }
  return n;
}

std::uint64_t read_le(const unsigned char* p, std::size_t n) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

float half_to_float(std::uint16_t h) {
  const int sign = (h >> 15) & 1;
  const int exponent = (h >> 10) & 0x1F;
  const int mantissa = h & 0x3FF;
  float magnitude;
  if (exponent == 0)
    magnitude = std::ldexp(static_cast<float>(mantissa), -24);
  else if (exponent == 31)
    magnitude = mantissa ? std::numeric_limits<float>::quiet_NaN() : std::numeric_limits<float>::infinity();
  else
    magnitude = std::ldexp(static_cast<float>(mantissa | 0x400), exponent - 25);
  return sign ? -magnitude : magnitude;
}

// The bit pattern of element `i` of the payload as an unsigned integer in host order.
std::uint64_t element_bits(const NpyArray& a, std::size_t i) {
  const std::size_t size = a.dtype.item_size;
  unsigned char buf[8];
  std::memcpy(buf, a.payload.data() + i * size, size);
  if (a.dtype.big_endian) std::reverse(buf, buf + size);
  return read_le(buf, size);
}

// Index into the stored payload of each element in row-major order (identity unless fortran order).
std::vector<std::size_t> row_major_sources(const NpyArray& a) {
  const std::size_t n = a.element_count();
  std::vector<std::size_t> src(n);
  if (!a.fortran_order || a.shape.size() < 2) {
    for (std::size_t i = 0; i < n; ++i) src[i] = i;
    return src;
  }
  const std::size_t dims = a.shape.size();
  std::vector<std::size_t> column_stride(dims, 1), index(dims, 0);
  for (std::size_t k = 1; k < dims; ++k) column_stride[k] = column_stride[k - 1] * a.shape[k - 1];
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t offset = 0;
    for (std::size_t k = 0; k < dims; ++k) offset += index[k] * column_stride[k];
    src[i] = offset;
    for (std::size_t k = dims; k-- > 0;) {  // odometer, last axis fastest
      if (++index[k] < a.shape[k]) break;
      index[k] = 0;
    }
  }
  return src;
}

std::string pad_header(std::string dict, std::size_t prefix) {
  const std::size_t unpadded = prefix + dict.size() + 1;  // +1 for the closing newline
  dict.append((kHeaderAlignment - unpadded % kHeaderAlignment) % kHeaderAlignment, ' ');
  dict.push_back('\n');
  return dict;
}

}  // namespace

std::string NpyDtype::descr() const {
  const char order = item_size == 1 ? '|' : (big_endian ? '>' : '<');
  return std::string(1, order) + static_cast<char>(kind) + std::to_string(item_size);
}

std::size_t NpyArray::element_count() const {
  std::size_t n = 1;
  for (std::size_t d : shape) n *= d;
  return n;
}

std::string shape_text(const std::vector<std::size_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

NpyArray parse_npy(std::string_view bytes, const std::string& file) {
  if (bytes.size() < kMagic.size() + 2 || bytes.substr(0, kMagic.size()) != kMagic)
    fail(file, "not a .npy file: it does not start with the magic \\x93NUMPY");
  const auto major = static_cast<unsigned char>(bytes[6]);
  const auto minor = static_cast<unsigned char>(bytes[7]);
  if ((major != 1 && major != 2 && major != 3) || minor != 0)
    fail(file, "unsupported .npy format version " + std::to_string(major) + "." + std::to_string(minor) +
                   " (supported: 1.0, 2.0, 3.0)");
  const std::size_t length_bytes = major == 1 ? 2 : 4;
  const std::size_t header_start = 8 + length_bytes;
  if (bytes.size() < header_start)
    fail(file, "truncated .npy file: " + std::to_string(bytes.size()) + " bytes, the header length field ends at " +
                   std::to_string(header_start));
  const std::size_t header_len = read_le(reinterpret_cast<const unsigned char*>(bytes.data()) + 8, length_bytes);
  if (bytes.size() - header_start < header_len)
    fail(file, "truncated .npy header: file has " + std::to_string(bytes.size()) + " bytes, header needs " +
                   std::to_string(header_start + header_len));
  const std::string_view header = bytes.substr(header_start, header_len);

  std::optional<HeaderValue> descr, fortran, shape;
  for (auto& [key, value] : HeaderParser(header, file).parse_dict()) {
    if (key == "descr")
      descr = std::move(value);
    else if (key == "fortran_order")
      fortran = std::move(value);
    else if (key == "shape")
      shape = std::move(value);
    else
      fail(file, "unexpected key '" + key + "' in the .npy header");
  }
  if (!descr || !fortran || !shape)
    fail(file, std::string("the .npy header lacks '") +
                   (!descr     ? "descr"
                    : !fortran ? "fortran_order"
                               : "shape") +
                   "' in \"" + std::string(header) + "\"");
  if (descr->kind == HeaderValue::Kind::list)
    fail(file, "structured dtype " + descr->text + " is not supported; expected a plain numeric dtype like '<f4'");
  if (descr->kind != HeaderValue::Kind::string) fail(file, "'descr' is not a string: " + descr->text);
  if (fortran->kind != HeaderValue::Kind::boolean)
    fail(file, "'fortran_order' must be True or False, found " + fortran->text);
  if (shape->kind != HeaderValue::Kind::tuple) fail(file, "'shape' must be a tuple of integers, found " + shape->text);

  NpyArray a;
  a.dtype = parse_descr(descr->text, file);
  a.fortran_order = fortran->flag;
  a.shape = shape->dims;
  const std::size_t count = checked_element_count(a.shape, file);
  if (count > std::numeric_limits<std::size_t>::max() / a.dtype.item_size)
    fail(file, "shape " + shape_text(a.shape) + " is too large");
  const std::size_t needed = count * a.dtype.item_size;
  const std::size_t data_start = header_start + header_len;
  const std::size_t available = bytes.size() - data_start;
  if (available < needed)
    fail(file, "truncated .npy data: " + std::to_string(available) + " bytes after the header, shape " +
                   shape_text(a.shape) + " of '" + a.dtype.descr() + "' needs " + std::to_string(needed));
  if (available > needed)
    fail(file, std::to_string(available - needed) + " unexpected bytes after the data of shape " + shape_text(a.shape) +
                   " of '" + a.dtype.descr() + "'");
  a.payload.assign(bytes.substr(data_start, needed));
  return a;
}

NpyArray read_npy(const std::filesystem::path& path) { return parse_npy(detail::read_input_file(path), path.string()); }

std::string encode_npy(const NpyArray& array) {
  if (array.payload.size() != array.element_count() * array.dtype.item_size)
    throw Error("npy payload has " + std::to_string(array.payload.size()) + " bytes, shape " + shape_text(array.shape) +
                " of '" + array.dtype.descr() + "' needs " +
                std::to_string(array.element_count() * array.dtype.item_size));
  const std::string dict = "{'descr': '" + array.dtype.descr() +
                           "', 'fortran_order': " + (array.fortran_order ? "True" : "False") +
                           ", 'shape': " + shape_text(array.shape) + ", }";
  std::string header = pad_header(dict, kMagic.size() + 2 + 2);
  unsigned char major = 1;
  if (header.size() > std::numeric_limits<std::uint16_t>::max()) {
    major = 2;
    header = pad_header(dict, kMagic.size() + 2 + 4);
  }
  std::string out(kMagic);
  out.push_back(static_cast<char>(major));
  out.push_back('\0');
  const std::size_t length_bytes = major == 1 ? 2 : 4;
  for (std::size_t i = 0; i < length_bytes; ++i) out.push_back(static_cast<char>((header.size() >> (8 * i)) & 0xFF));
  out += header;
  out += array.payload;
  return out;
}

void write_npy(const std::filesystem::path& path, const NpyArray& array) { write_file_atomic(path, encode_npy(array)); }

std::vector<float> npy_to_float32(const NpyArray& array) {
  const std::vector<std::size_t> src = row_major_sources(array);
  std::vector<float> out(src.size());
  const std::size_t size = array.dtype.item_size;
  for (std::size_t i = 0; i < src.size(); ++i) {
    const std::uint64_t bits = element_bits(array, src[i]);
    switch (array.dtype.kind) {
      case NpyKind::floating:
        if (size == 2)
          out[i] = half_to_float(static_cast<std::uint16_t>(bits));
        else if (size == 4)
          out[i] = std::bit_cast<float>(static_cast<std::uint32_t>(bits));
        else
          out[i] = static_cast<float>(std::bit_cast<double>(bits));
        break;
      case NpyKind::signed_int: {
        const unsigned shift = static_cast<unsigned>(64 - 8 * size);
        out[i] = static_cast<float>(static_cast<std::int64_t>(bits << shift) >> shift);
        break;
      }
      case NpyKind::unsigned_int:
      case NpyKind::boolean:
        out[i] = static_cast<float>(bits);
        break;
    }
  }
  return out;
}

std::vector<std::int64_t> npy_to_int64(const NpyArray& array, const std::string& file) {
  if (array.dtype.kind == NpyKind::floating)
    fail(file, "expected an integer array, found dtype '" + array.dtype.descr() + "'");
  const std::vector<std::size_t> src = row_major_sources(array);
  std::vector<std::int64_t> out(src.size());
  const std::size_t size = array.dtype.item_size;
  for (std::size_t i = 0; i < src.size(); ++i) {
    const std::uint64_t bits = element_bits(array, src[i]);
    if (array.dtype.kind == NpyKind::signed_int) {
      const unsigned shift = static_cast<unsigned>(64 - 8 * size);
      out[i] = static_cast<std::int64_t>(bits << shift) >> shift;
    } else {
      if (bits > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
        fail(file, "element " + std::to_string(i) + " = " + std::to_string(bits) + " does not fit in int64");
      out[i] = static_cast<std::int64_t>(bits);
    }
  }
  return out;
}

NpyArray make_npy_raw(NpyDtype dtype, std::vector<std::size_t> shape, const void* data, std::size_t count) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  if (a.element_count() != count)
    throw Error("shape " + shape_text(a.shape) + " holds " + std::to_string(a.element_count()) + " elements, got " +
                std::to_string(count));
  a.payload.assign(static_cast<const char*>(data), count * dtype.item_size);
  return a;
}

}  // namespace psa::data
