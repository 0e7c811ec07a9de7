// The torch.save pickle parser on hand-assembled streams: values, tensors over storages, and every kind of
// malformed input rejected with a message naming the opcode and the byte.
#include <gtest/gtest.h>

#include <string>

#include "psa/common/error.hpp"
#include "psa/data/torch_pickle.hpp"

namespace pk = psa::data::pickle;
using Kind = pk::Value::Kind;

namespace {

// BINUNICODE of `s`.
std::string str(const std::string& s) {
  std::string out = "X";
  const auto n = static_cast<std::uint32_t>(s.size());
  for (int i = 0; i < 4; ++i) out += static_cast<char>((n >> (8 * i)) & 0xff);
  return out + s;
}

std::string bin(std::initializer_list<int> bytes) {
  std::string out;
  for (int b : bytes) out += static_cast<char>(b);
  return out;
}

// _rebuild_tensor_v2(storage(float32, key, numel), offset, (size,), (stride,), False, OrderedDict())
std::string tensor_stream(int offset, int size, int stride, int numel) {
  return bin({0x80, 2}) + "ctorch._utils\n_rebuild_tensor_v2\n(" + "(" + str("storage") + "ctorch\nFloatStorage\n" + str("0") +
         str("cpu") + bin({'K', numel}) + "tQ" + bin({'K', offset, 'K', size, 0x85, 'K', stride, 0x85, 0x89}) +
         "ccollections\nOrderedDict\n)R" + "tR.";
}

std::string error_of(const std::string& stream) {
  try {
    (void)pk::parse_torch_pickle(stream);
  } catch (const psa::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(TorchPickle, DictWithSetItemsAndSetItem) {
  // {"a": 5, "b": 1.5} via MARK ... SETITEMS, then {"c": -1} via a single SETITEM (what Python writes for one entry).
  const std::string two = bin({0x80, 2}) + "}q" + bin({0}) + "(" + str("a") + bin({'K', 5}) + str("b") +
                          bin({'G', 0x3f, 0xf8, 0, 0, 0, 0, 0, 0}) + "u.";
  const auto doc = pk::parse_torch_pickle(two);
  ASSERT_EQ(doc.root().kind, Kind::dict);
  ASSERT_EQ(doc.root().entries.size(), 2u);
  EXPECT_EQ(doc.root().find("a")->integer, 5);
  EXPECT_DOUBLE_EQ(doc.root().find("b")->floating, 1.5);
  EXPECT_EQ(doc.root().find("zzz"), nullptr);
  const auto one = pk::parse_torch_pickle(bin({0x80, 2}) + "}" + str("c") + bin({'J', 0xff, 0xff, 0xff, 0xff}) + "s.");
  EXPECT_EQ(one.root().find("c")->integer, -1);
}

TEST(TorchPickle, LongIntegersAreTwosComplement) {
  EXPECT_EQ(pk::parse_torch_pickle(bin({0x8a, 2, 0x00, 0xff}) + ".").root().integer, -256);
  EXPECT_EQ(pk::parse_torch_pickle(bin({0x8a, 0}) + ".").root().integer, 0);
  EXPECT_EQ(pk::parse_torch_pickle(bin({0x8a, 3, 0x01, 0x00, 0x01}) + ".").root().integer, 65537);
  EXPECT_NE(error_of(bin({0x8a, 9, 0, 0, 0, 0, 0, 0, 0, 0, 1}) + ".").find("does not fit 64 bits"), std::string::npos);
}

TEST(TorchPickle, TensorOverAStorage) {
  const auto doc = pk::parse_torch_pickle(tensor_stream(/*offset=*/1, /*size=*/2, /*stride=*/2, /*numel=*/6));
  ASSERT_EQ(doc.root().kind, Kind::tensor);
  const pk::TensorRef& t = doc.root().tensor;
  EXPECT_EQ(t.dtype, "float32");
  EXPECT_EQ(t.storage_key, "0");
  EXPECT_EQ(t.storage_numel, 6);
  EXPECT_EQ(t.offset, 1);
  EXPECT_EQ(t.size, (std::vector<std::int64_t>{2}));
  EXPECT_EQ(t.stride, (std::vector<std::int64_t>{2}));
  EXPECT_EQ(pk::dtype_size(t.dtype), 4);
}

TEST(TorchPickle, TensorPastItsStorageIsRejected) {
  // Elements 1, 3, 5 fit a storage of 6; 1, 3, 5, 7 do not.
  EXPECT_NO_THROW((void)pk::parse_torch_pickle(tensor_stream(1, 3, 2, 6)));
  const std::string message = error_of(tensor_stream(1, 4, 2, 6));
  EXPECT_NE(message.find("reads element 7 of a storage of 6"), std::string::npos) << message;
}

TEST(TorchPickle, MalformedStreamsNameTheOpcodeAndByte) {
  const std::string good = tensor_stream(0, 2, 1, 2);
  std::string message = error_of(good.substr(0, good.size() - 1));
  EXPECT_NE(message.find("ends before its STOP"), std::string::npos) << message;
  message = error_of(bin({0x80, 2, 0xff}) + ".");
  EXPECT_NE(message.find("opcode 0xff at byte 2"), std::string::npos) << message;
  message = error_of("h" + bin({5}) + ".");
  EXPECT_NE(message.find("memo entry 5 was never stored"), std::string::npos) << message;
  message = error_of("s.");
  EXPECT_NE(message.find("empty stack"), std::string::npos) << message;
  message = error_of("}(" + str("a") + "u.");
  EXPECT_NE(message.find("odd number"), std::string::npos) << message;
  message = error_of("NN.");
  EXPECT_NE(message.find("2 values on the stack"), std::string::npos) << message;
  message = error_of(bin({'X', 0xff, 0xff, 0xff, 0x7f}) + "abc.");
  EXPECT_NE(message.find("needs 2147483647 bytes, 4 left"), std::string::npos) << message;
  message = error_of(bin({0x80, 2}) + "(" + str("storage") + "ctorch\nComplexFloatStorage\n" + str("0") + str("cpu") + "K" + bin({1}) + "tQ.");
  EXPECT_NE(message.find("ComplexFloatStorage"), std::string::npos) << message;
  EXPECT_NE(error_of(""), "");
}

TEST(TorchPickle, AContainerInsideItselfIsHarmless) {
  // l = []; l.append(l): the memo makes cycles possible; the document owns every value, so nothing leaks or recurses.
  const auto doc = pk::parse_torch_pickle("]q" + bin({0}) + "h" + bin({0}) + "a.");
  ASSERT_EQ(doc.root().kind, Kind::list);
  ASSERT_EQ(doc.root().items.size(), 1u);
  EXPECT_EQ(doc.root().items[0], &doc.root());
}

TEST(TorchPickle, UnknownObjectsAreOpaque) {
  // argparse.Namespace(...) as NEWOBJ plus BUILD, as a training script's saved arguments look.
  const auto doc = pk::parse_torch_pickle(bin({0x80, 2}) + "}" + str("args") + "cargparse\nNamespace\n)\x81}" + str("lr") +
                                          bin({'K', 1}) + "sbs.");
  const pk::Value* args = doc.root().find("args");
  ASSERT_NE(args, nullptr);
  EXPECT_EQ(args->kind, Kind::object);
  EXPECT_EQ(args->text, "argparse.Namespace");
}
