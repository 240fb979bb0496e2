// Files written from Python (tools/write_safetensors_samples.py) are read back bit-exactly.
#include <track2act/io/safetensors.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <string>

namespace {

std::string hex_of(const std::uint8_t* p, std::size_t n) {
  static const char digits[] = "0123456789abcdef";
  std::string s;
  for (std::size_t i = 0; i < n; ++i) {
    s += digits[p[i] >> 4];
    s += digits[p[i] & 15];
  }
  return s;
}

void check_against_expected(const std::string& stem) {
  const std::string dir = std::string(T2A_TEST_DATA_DIR) + "/safetensors/";
  std::ifstream expected_file(dir + stem + ".expected.json");
  ASSERT_TRUE(expected_file) << "missing " << dir << stem << ".expected.json";
  const auto expected = nlohmann::json::parse(expected_file);
  const auto file = t2a::io::SafeTensors::open(dir + stem + ".safetensors");

  for (const auto& [key, value] : expected["metadata"].items()) EXPECT_EQ(file.metadata().at(key), value);
  ASSERT_EQ(file.size(), expected["tensors"].size());
  for (const auto& t : expected["tensors"]) {
    const std::string name = t["name"];
    SCOPED_TRACE(stem + ": " + name);
    const auto& info = file.info(name);
    EXPECT_EQ(t2a::io::dtype_name(info.dtype), t["dtype"].get<std::string>());
    EXPECT_EQ(info.shape, t["shape"].get<std::vector<std::int64_t>>());
    EXPECT_EQ(hex_of(file.bytes(info), info.num_bytes()), t["hex"].get<std::string>());
    const auto values = t["values"].get<std::vector<double>>();
    const bool is_float = info.dtype == t2a::io::Dtype::kF32 || info.dtype == t2a::io::Dtype::kF16 ||
                          info.dtype == t2a::io::Dtype::kBF16 || info.dtype == t2a::io::Dtype::kF64;
    const auto as_double = file.to_double(name);
    ASSERT_EQ(as_double.size(), values.size());
    for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(as_double[i], values[i]) << "element " << i;
    if (!is_float) {
      const auto as_int = file.to_int64(name);
      for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(static_cast<double>(as_int[i]), values[i]);
    } else if (info.dtype != t2a::io::Dtype::kF64) {
      const auto as_float = file.to_float(name);  // F32/F16/BF16 are exact in float
      for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(static_cast<double>(as_float[i]), values[i]);
    }
  }
}

}  // namespace

TEST(SafeTensorsInterop, ReadsAFileWrittenWithPythonStructAndJson) { check_against_expected("plain"); }

TEST(SafeTensorsInterop, ReadsTorchTensorsBitExactly) { check_against_expected("torch"); }
