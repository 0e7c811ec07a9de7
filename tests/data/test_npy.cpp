#include <gtest/gtest.h>

#include <cmath>

#include "data_test_helpers.hpp"
#include "psa/data/npy.hpp"
#include "test_support.hpp"

namespace {
using psa::data::NpyArray;
using psa::data::NpyKind;

// A .npy file built by hand, so the tests do not depend on our own writer.
std::string npy_bytes(int major, int minor, const std::string& dict, const std::string& payload) {
  std::string header = dict;
  const std::size_t prefix = major == 1 ? 10 : 12;
  while ((prefix + header.size() + 1) % 64 != 0) header.push_back(' ');
  header.push_back('\n');
  std::string out = "\x93NUMPY";
  out.push_back(static_cast<char>(major));
  out.push_back(static_cast<char>(minor));
  const std::size_t len_bytes = major == 1 ? 2 : 4;
  for (std::size_t i = 0; i < len_bytes; ++i) out.push_back(static_cast<char>((header.size() >> (8 * i)) & 0xFF));
  return out + header + payload;
}

std::string f4_dict(const std::string& shape, bool fortran = false) {
  return std::string("{'descr': '<f4', 'fortran_order': ") + (fortran ? "True" : "False") + ", 'shape': " + shape +
         ", }";
}

TEST(Npy, ParsesHandBuiltVersion1) {
  const auto a = psa::data::parse_npy(npy_bytes(1, 0, f4_dict("(2, 3)"), psa::test::float_bytes({1, 2, 3, 4, 5, 6})));
  EXPECT_EQ(a.shape, (std::vector<std::size_t>{2, 3}));
  EXPECT_EQ(a.dtype.kind, NpyKind::floating);
  EXPECT_EQ(a.dtype.item_size, 4u);
  EXPECT_EQ(psa::data::npy_to_float32(a), (std::vector<float>{1, 2, 3, 4, 5, 6}));
}

TEST(Npy, ParsesVersions2And3) {
  for (int major : {2, 3}) {
    const auto a = psa::data::parse_npy(npy_bytes(major, 0, f4_dict("(1, 2)"), psa::test::float_bytes({7, 8})));
    EXPECT_EQ(psa::data::npy_to_float32(a), (std::vector<float>{7, 8})) << "version " << major;
  }
}

TEST(Npy, AcceptsDoubleQuotesNoSpacesAndPython2Longs) {
  const std::string dict = "{\"descr\":\"<f4\",\"shape\":(2L,1L),\"fortran_order\":False}";
  const auto a = psa::data::parse_npy(npy_bytes(1, 0, dict, psa::test::float_bytes({1, 2})));
  EXPECT_EQ(a.shape, (std::vector<std::size_t>{2, 1}));
}

TEST(Npy, FortranOrderIsTransposedToRowMajor) {
  // Column-major payload of [[1, 2, 3], [4, 5, 6]].
  const auto a =
      psa::data::parse_npy(npy_bytes(1, 0, f4_dict("(2, 3)", true), psa::test::float_bytes({1, 4, 2, 5, 3, 6})));
  EXPECT_TRUE(a.fortran_order);
  EXPECT_EQ(psa::data::npy_to_float32(a), (std::vector<float>{1, 2, 3, 4, 5, 6}));
}

TEST(Npy, FortranOrderThreeDimensions) {
  // Shape (2, 2, 2): element (i, j, k) = 100 i + 10 j + k, stored column-major (i fastest).
  std::vector<float> stored;
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) stored.push_back(static_cast<float>(100 * i + 10 * j + k));
  const auto a = psa::data::parse_npy(npy_bytes(1, 0, f4_dict("(2, 2, 2)", true), psa::test::float_bytes(stored)));
  EXPECT_EQ(psa::data::npy_to_float32(a), (std::vector<float>{0, 1, 10, 11, 100, 101, 110, 111}));
}

TEST(Npy, ConvertsDoubleHalfBigEndianAndIntegers) {
  const std::vector<double> d = {1.5, -2.25};
  std::string payload(16, '\0');
  std::memcpy(payload.data(), d.data(), 16);
  auto a = psa::data::parse_npy(npy_bytes(1, 0, "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }", payload));
  EXPECT_EQ(psa::data::npy_to_float32(a), (std::vector<float>{1.5f, -2.25f}));

  // float16: 1.0 = 0x3C00, -2.0 = 0xC000, +inf = 0x7C00, smallest subnormal = 0x0001.
  const std::string half = std::string("\x00\x3C\x00\xC0\x00\x7C\x01\x00", 8);
  a = psa::data::parse_npy(npy_bytes(1, 0, "{'descr': '<f2', 'fortran_order': False, 'shape': (4,), }", half));
  const auto h = psa::data::npy_to_float32(a);
  EXPECT_EQ(h[0], 1.0f);
  EXPECT_EQ(h[1], -2.0f);
  EXPECT_TRUE(std::isinf(h[2]));
  EXPECT_FLOAT_EQ(h[3], std::ldexp(1.0f, -24));

  // Big-endian float32 1.0 = 3F 80 00 00.
  a = psa::data::parse_npy(
      npy_bytes(1, 0, "{'descr': '>f4', 'fortran_order': False, 'shape': (1,), }", std::string("\x3F\x80\x00\x00", 4)));
  EXPECT_EQ(psa::data::npy_to_float32(a), std::vector<float>{1.0f});

  // int16 -3 and 300; uint8 255.
  a = psa::data::parse_npy(
      npy_bytes(1, 0, "{'descr': '<i2', 'fortran_order': False, 'shape': (2,), }", std::string("\xFD\xFF\x2C\x01", 4)));
  EXPECT_EQ(psa::data::npy_to_int64(a), (std::vector<std::int64_t>{-3, 300}));
  EXPECT_EQ(psa::data::npy_to_float32(a), (std::vector<float>{-3, 300}));
  a = psa::data::parse_npy(npy_bytes(1, 0, "{'descr': '|u1', 'fortran_order': False, 'shape': (1,), }", "\xFF"));
  EXPECT_EQ(psa::data::npy_to_int64(a), std::vector<std::int64_t>{255});
}

TEST(Npy, IntegerConversionRejectsFloats) {
  const auto a = psa::data::parse_npy(npy_bytes(1, 0, f4_dict("(1,)"), psa::test::float_bytes({1})));
  psa::test::expect_psa_error([&] { psa::data::npy_to_int64(a, "l.npy"); }, {"l.npy", "integer", "<f4"});
}

TEST(Npy, WriterRoundTripAndAlignment) {
  psa::test::TempDir tmp;
  const std::vector<float> v = {1, 2, 3, 4, 5, 6};
  psa::data::write_npy(tmp / "a.npy", psa::data::make_npy(v, {3, 2}));
  const std::string bytes = psa::test::read_bytes(tmp / "a.npy");
  EXPECT_EQ((bytes.size() - v.size() * sizeof(float)) % 64, 0u);  // data starts 64-byte aligned, as numpy writes
  const NpyArray r = psa::data::read_npy(tmp / "a.npy");
  EXPECT_EQ(r.shape, (std::vector<std::size_t>{3, 2}));
  EXPECT_EQ(psa::data::npy_to_float32(r), v);
  const std::vector<std::int32_t> ints = {-1, 7};
  psa::data::write_npy(tmp / "i.npy", psa::data::make_npy(ints, {2}));
  const NpyArray ri = psa::data::read_npy(tmp / "i.npy");
  EXPECT_EQ(ri.dtype.descr(), "<i4");
  EXPECT_EQ(psa::data::npy_to_int64(ri), (std::vector<std::int64_t>{-1, 7}));
}

TEST(Npy, OneByteTypesHaveNoByteOrder) {
  // Found by fuzzing: '>i1' parsed as big-endian, was written back as '|i1', and the round trip changed the dtype.
  for (const char* order : {"<", ">", "|", "="}) {
    const std::string dict = std::string("{'descr': '") + order + "i1', 'fortran_order': False, 'shape': (3,), }";
    const NpyArray a = psa::data::parse_npy(npy_bytes(1, 0, dict, std::string("\x01\xff\x03", 3)), "a.npy");
    EXPECT_FALSE(a.dtype.big_endian) << order;
    EXPECT_EQ(a.dtype.descr(), "|i1") << order;
    EXPECT_EQ(psa::data::npy_to_int64(a, "a.npy"), (std::vector<std::int64_t>{1, -1, 3})) << order;
    const NpyArray again = psa::data::parse_npy(psa::data::encode_npy(a), "again.npy");
    EXPECT_TRUE(again.dtype == a.dtype) << order;
  }
}

TEST(Npy, ZeroRowsAndScalar) {
  const auto e = psa::data::parse_npy(npy_bytes(1, 0, f4_dict("(0, 6)"), ""));
  EXPECT_EQ(e.element_count(), 0u);
  EXPECT_TRUE(psa::data::npy_to_float32(e).empty());
  const auto s = psa::data::parse_npy(npy_bytes(1, 0, f4_dict("()"), psa::test::float_bytes({3})));
  EXPECT_EQ(psa::data::npy_to_float32(s), std::vector<float>{3});
  EXPECT_EQ(psa::data::shape_text({}), "()");
  EXPECT_EQ(psa::data::shape_text({5}), "(5,)");
}

TEST(Npy, WrongMagic) {
  std::string bytes = npy_bytes(1, 0, f4_dict("(1,)"), psa::test::float_bytes({1}));
  bytes[1] = 'X';
  psa::test::expect_psa_error([&] { psa::data::parse_npy(bytes, "m.npy"); }, {"m.npy", "magic"});
  psa::test::expect_psa_error([&] { psa::data::parse_npy("", "e.npy"); }, {"e.npy", "magic"});
}

TEST(Npy, UnsupportedVersions) {
  psa::test::expect_psa_error([&] { psa::data::parse_npy(npy_bytes(4, 0, f4_dict("(1,)"), "abcd"), "v.npy"); },
                              {"v.npy", "version 4.0"});
  psa::test::expect_psa_error([&] { psa::data::parse_npy(npy_bytes(1, 1, f4_dict("(1,)"), "abcd"), "v.npy"); },
                              {"version 1.1"});
}

TEST(Npy, TruncatedHeaderAndData) {
  const std::string full = npy_bytes(1, 0, f4_dict("(4, 6)"), psa::test::float_bytes(std::vector<float>(24, 1)));
  psa::test::expect_psa_error([&] { psa::data::parse_npy(full.substr(0, 9), "t.npy"); }, {"t.npy", "truncated"});
  psa::test::expect_psa_error([&] { psa::data::parse_npy(full.substr(0, 40), "t.npy"); }, {"truncated .npy header"});
  psa::test::expect_psa_error([&] { psa::data::parse_npy(full.substr(0, full.size() - 3), "t.npy"); },
                              {"truncated .npy data", "93 bytes", "(4, 6)", "needs 96"});
  psa::test::expect_psa_error([&] { psa::data::parse_npy(full + "xx", "t.npy"); }, {"2 unexpected bytes"});
}

TEST(Npy, UnsupportedDtypes) {
  for (const char* descr : {"<c8", "<U4", "<f16", "<i3", "O", "<b2"}) {
    const std::string dict = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (1,), }";
    psa::test::expect_psa_error([&] { psa::data::parse_npy(npy_bytes(1, 0, dict, "xxxxxxxx"), "d.npy"); },
                                {"d.npy", "unsupported dtype"});
  }
  const std::string structured = "{'descr': [('x', '<f4'), ('y', '<f4')], 'fortran_order': False, 'shape': (1,), }";
  psa::test::expect_psa_error([&] { psa::data::parse_npy(npy_bytes(1, 0, structured, "xxxxxxxx"), "s.npy"); },
                              {"structured dtype"});
}

TEST(Npy, MalformedDicts) {
  const auto expect_bad = [](const std::string& dict, const std::string& part) {
    psa::test::expect_psa_error([&] { psa::data::parse_npy(npy_bytes(1, 0, dict, "abcd"), "h.npy"); }, {"h.npy", part});
  };
  expect_bad("{'descr': '<f4', 'shape': (1,), }", "lacks 'fortran_order'");
  expect_bad("{'descr': '<f4', 'fortran_order': False, }", "lacks 'shape'");
  expect_bad("{'descr': '<f4', 'fortran_order': maybe, 'shape': (1,), }", "fortran_order");
  expect_bad("{'descr': '<f4', 'fortran_order': False, 'shape': (1, x), }", "dimension");
  expect_bad("{'descr': '<f4', 'fortran_order': False, 'shape': 1, }", "'shape' must be a tuple");
  expect_bad("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'extra': 1}", "unexpected key 'extra'");
  expect_bad("{'descr': '<f4', 'fortran_order': False, 'shape': (1,)", "expected ',' or '}'");
  expect_bad("['descr']", "expected '{'");
  expect_bad("{'descr: '<f4'}", "expected ':'");
  expect_bad("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999999,), }", "too large");
}

TEST(Npy, HugeShapeDoesNotAllocate) {
  // 2^62 elements would overflow the byte count; it must be refused, not attempted.
  const std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (4611686018427387904, 4), }";
  psa::test::expect_psa_error([&] { psa::data::parse_npy(npy_bytes(1, 0, dict, "abcd"), "big.npy"); },
                              {"big.npy", "too large"});
}

TEST(Npy, TruncationsAndByteFlipsNeverCrash) {
  const std::string bytes = psa::data::encode_npy(psa::data::make_npy(std::vector<float>(12, 1.5f), {2, 6}));
  std::size_t rejected = 0;
  const auto attempt = [&](const std::string& content) {
    try {
      psa::data::npy_to_float32(psa::data::parse_npy(content, "f.npy"));
    } catch (const psa::Error&) {
      ++rejected;
    }
  };
  for (std::size_t n = 0; n < bytes.size(); ++n) attempt(bytes.substr(0, n));
  EXPECT_EQ(rejected, bytes.size());  // every strict prefix is invalid
  for (std::size_t i = 0; i < 128; ++i)
    for (char b : {'\0', '9', ' ', '(', ')', '\'', ',', '\xff'}) {
      std::string flipped = bytes;
      flipped[i] = b;
      attempt(flipped);
    }
}

}  // namespace
