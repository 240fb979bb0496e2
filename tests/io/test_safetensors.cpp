#include <track2act/io/safetensors.hpp>

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace {

using t2a::io::Dtype;
using t2a::io::SafeTensors;
using t2a::io::SafeTensorsWriter;

// A file from a header text and a data section; header_size overrides the length field.
std::vector<std::uint8_t> raw_file(const std::string& header, std::size_t data_bytes,
                                   std::uint64_t header_size = UINT64_MAX) {
  std::vector<std::uint8_t> out(8);
  const std::uint64_t n = header_size == UINT64_MAX ? header.size() : header_size;
  std::memcpy(out.data(), &n, 8);
  out.insert(out.end(), header.begin(), header.end());
  out.resize(out.size() + data_bytes, 0x5a);
  return out;
}

// Expects a FormatError whose message contains `fragment`.
void expect_format_error(const std::vector<std::uint8_t>& bytes, const std::string& fragment) {
  try {
    SafeTensors::from_bytes(bytes, "bad.safetensors");
    ADD_FAILURE() << "no error; expected one mentioning '" << fragment << "'";
  } catch (const t2a::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.safetensors"), std::string::npos) << e.what();
  }
}

SafeTensors sample() {
  SafeTensorsWriter w;
  const float a[6] = {1, 2, 3, 4, 5, 6};
  const std::int64_t b[2] = {-5, 9};
  const std::uint16_t h[2] = {0x3c00, 0xc000};  // 1.0, -2.0 in half
  w.add_f32("blocks.0.attn.qkv.weight", {2, 3}, a);
  w.add("blocks.0.step", Dtype::kI64, {2}, b, sizeof b);
  w.add("blocks.0.half", Dtype::kF16, {2}, h, sizeof h);
  w.set_metadata("num_heads", "4");
  return SafeTensors::from_bytes(w.serialize(), "sample.safetensors");
}

}  // namespace

TEST(SafeTensors, RoundTripsTensorsAndMetadataThroughTheWriter) {
  const SafeTensors f = sample();
  EXPECT_EQ(f.size(), 3u);
  EXPECT_EQ(f.metadata().at("num_heads"), "4");
  EXPECT_EQ(f.metadata_or("missing", "x"), "x");
  const auto& info = f.info("blocks.0.attn.qkv.weight");
  EXPECT_EQ(info.dtype, Dtype::kF32);
  EXPECT_EQ(info.shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(f.to_float("blocks.0.attn.qkv.weight"), (std::vector<float>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(f.to_int64("blocks.0.step"), (std::vector<std::int64_t>{-5, 9}));
  EXPECT_EQ(f.to_float("blocks.0.half"), (std::vector<float>{1.0f, -2.0f}));
  EXPECT_EQ(f.to_double("blocks.0.step"), (std::vector<double>{-5.0, 9.0}));
  EXPECT_EQ(f.names(), (std::vector<std::string>{"blocks.0.attn.qkv.weight", "blocks.0.step", "blocks.0.half"}));
  EXPECT_NO_THROW(f.expect_shape("blocks.0.step", {2}));
  EXPECT_THROW(f.expect_shape("blocks.0.step", {1, 2}), t2a::ShapeError);
  EXPECT_THROW(f.to_int64("blocks.0.half"), t2a::FormatError);
  float too_small[5];
  EXPECT_THROW(f.read_float("blocks.0.attn.qkv.weight", too_small, 5), t2a::ShapeError);
}

TEST(SafeTensors, MissingTensorErrorNamesItAndTheNearestNames) {
  const SafeTensors f = sample();
  try {
    f.info("blocks.0.attn.qkv.weigth");
    FAIL() << "no error";
  } catch (const t2a::NotFoundError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'blocks.0.attn.qkv.weigth'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("nearest names: 'blocks.0.attn.qkv.weight'"), std::string::npos) << msg;
  }
}

TEST(SafeTensors, OpensFilesByMappingThem) {
  const std::string path = ::testing::TempDir() + "/t2a_sample.safetensors";
  SafeTensorsWriter w;
  const double v[3] = {0.5, -1.25, 3.0};
  w.add("v", Dtype::kF64, {3}, v, sizeof v);
  w.write(path);
  const SafeTensors f = SafeTensors::open(path);
  EXPECT_EQ(f.source(), path);
  EXPECT_EQ(f.to_double("v"), (std::vector<double>{0.5, -1.25, 3.0}));
  std::remove(path.c_str());
  EXPECT_EQ(f.to_float("v"), (std::vector<float>{0.5f, -1.25f, 3.0f}));  // the mapping outlives the unlink
  EXPECT_THROW(SafeTensors::open(path), t2a::IoError);
}

TEST(SafeTensors, EmptyFileAndEmptyTensorsAreValid) {
  SafeTensorsWriter w;
  EXPECT_EQ(SafeTensors::from_bytes(w.serialize()).size(), 0u);
  w.add_f32("none", {0, 7}, nullptr);
  const auto f = SafeTensors::from_bytes(w.serialize());
  EXPECT_TRUE(f.to_float("none").empty());
}

TEST(SafeTensors, WriterRejectsMisuse) {
  SafeTensorsWriter w;
  const float a[2] = {1, 2};
  w.add_f32("a", {2}, a);
  EXPECT_THROW(w.add_f32("a", {2}, a), t2a::InvalidArgument);
  EXPECT_THROW(w.add("b", Dtype::kF32, {3}, a, sizeof a), t2a::ShapeError);
  EXPECT_THROW(w.add("__metadata__", Dtype::kF32, {2}, a, sizeof a), t2a::InvalidArgument);
}

TEST(SafeTensors, HalfAndBfloat16ConversionsAreExact) {
  EXPECT_EQ(t2a::io::half_to_float(0x3c00), 1.0f);
  EXPECT_EQ(t2a::io::half_to_float(0x7bff), 65504.0f);
  EXPECT_EQ(t2a::io::half_to_float(0x0001), 5.9604644775390625e-08f);  // smallest subnormal
  EXPECT_EQ(t2a::io::half_to_float(0x0400), 6.103515625e-05f);         // smallest normal
  EXPECT_TRUE(std::isinf(t2a::io::half_to_float(0xfc00)));
  EXPECT_TRUE(std::isnan(t2a::io::half_to_float(0x7e00)));
  EXPECT_TRUE(std::signbit(t2a::io::half_to_float(0x8000)));
  EXPECT_EQ(t2a::io::bfloat16_to_float(0x3f80), 1.0f);
  EXPECT_EQ(t2a::io::bfloat16_to_float(0xc040), -3.0f);
}

// ---- Malformed input: each defect is a FormatError that names it ---------------------------------

TEST(SafeTensorsMalformed, FileShorterThanEightBytes) {
  expect_format_error({1, 2, 3}, "shorter than 8 bytes");
  expect_format_error({}, "shorter than 8 bytes");
}

TEST(SafeTensorsMalformed, HeaderLengthBeyondTheFile) {
  expect_format_error(raw_file("{}", 0, 3), "runs beyond the file");
  expect_format_error(raw_file("{}", 0, UINT64_MAX - 1), "runs beyond the file");
}

TEST(SafeTensorsMalformed, HeaderNotJsonOrNotAnObject) {
  expect_format_error(raw_file("{\"a\": ", 0), "not valid JSON");
  expect_format_error(raw_file("[1, 2]", 0), "not a JSON object");
  expect_format_error(raw_file("\"text\"", 0), "not a JSON object");
  expect_format_error(raw_file(std::string("{}\0", 3), 0), "not valid JSON");
}

TEST(SafeTensorsMalformed, DeepNestingIsRefused) {
  expect_format_error(raw_file(std::string(5000, '['), 0), "nested deeper");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [[1]], "data_offsets": [0, 4]}})", 4),
                      "nested deeper");
}

TEST(SafeTensorsMalformed, BadEntries) {
  expect_format_error(raw_file(R"({"a": 3})", 0), "entry is not an object");
  expect_format_error(raw_file(R"({"a": {"shape": [1], "data_offsets": [0, 4]}})", 4), "missing string 'dtype'");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "data_offsets": [0, 4]}})", 4), "missing array 'shape'");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0]}})", 4), "data_offsets");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4], "x": 1}})", 4),
                      "unexpected key 'x'");
  expect_format_error(raw_file(R"({"__metadata__": [1]})", 0), "'__metadata__' is not an object");
  expect_format_error(raw_file(R"({"__metadata__": {"k": 5}})", 0), "metadata 'k' is not a string");
}

TEST(SafeTensorsMalformed, UnknownDtype) {
  expect_format_error(raw_file(R"({"a": {"dtype": "F8_E4M3", "shape": [1], "data_offsets": [0, 1]}})", 1),
                      "unknown dtype 'F8_E4M3'");
}

TEST(SafeTensorsMalformed, NegativeFractionalOrAbsurdDimensions) {
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [-1], "data_offsets": [0, 4]}})", 4), "negative");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1.5], "data_offsets": [0, 4]}})", 4),
                      "not a non-negative integer");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [65536, 65536], "data_offsets": [0, 4]}})", 4),
                      "do not match");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1099511627777], "data_offsets": [0, 4]}})", 4),
                      "absurd dimension");
  expect_format_error(
      raw_file(R"({"a": {"dtype": "F64", "shape": [1048576, 1048576, 1048576, 1048576], "data_offsets": [0, 8]}})", 8),
      "overflows");
}

TEST(SafeTensorsMalformed, ByteSizeThatDoesNotMatchDtypeTimesShape) {
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [3], "data_offsets": [0, 8]}})", 8),
                      "8 bytes do not match dtype F32 x shape (3,)");
}

TEST(SafeTensorsMalformed, OffsetsOutOfRangeOrReversed) {
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}})", 4), "out of range");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [8, 4]}})", 8),
                      "end before they begin");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [-4, 0]}})", 8), "negative");
}

TEST(SafeTensorsMalformed, OverlappingGappedOrTrailingData) {
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]},
                                   "b": {"dtype": "F32", "shape": [2], "data_offsets": [4, 12]}})",
                               12),
                      "overlap");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]},
                                   "b": {"dtype": "F32", "shape": [1], "data_offsets": [8, 12]}})",
                               12),
                      "gap of 4 bytes before tensor 'b'");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]}})", 6),
                      "2 bytes after the last tensor");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [4, 8]}})", 8),
                      "gap of 4 bytes before tensor 'a'");
}

TEST(SafeTensorsMalformed, DuplicateNames) {
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]},
                                   "a": {"dtype": "F32", "shape": [1], "data_offsets": [4, 8]}})",
                               8),
                      "key 'a' twice");
  expect_format_error(raw_file(R"({"a": {"dtype": "F32", "dtype": "F64", "shape": [1], "data_offsets": [0, 4]}})", 4),
                      "key 'dtype' twice");
}

TEST(SafeTensorsMalformed, EveryTruncationOfAValidFileIsAnErrorOrValid) {
  const std::vector<std::uint8_t> good = [] {
    SafeTensorsWriter w;
    const float a[4] = {1, 2, 3, 4};
    w.add_f32("a", {2, 2}, a);
    w.set_metadata("k", "v");
    return w.serialize();
  }();
  for (std::size_t n = 0; n < good.size(); ++n) {
    std::vector<std::uint8_t> cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n));
    EXPECT_THROW(SafeTensors::from_bytes(cut), t2a::FormatError) << "prefix of " << n << " bytes";
  }
  EXPECT_NO_THROW(SafeTensors::from_bytes(good));
}
