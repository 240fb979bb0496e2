// Typed JSON access and the points-file reader: every wrong type is a FormatError naming the field.
#include <track2act/io/json_fields.hpp>
#include <track2act/io/points_io.hpp>

#include <gtest/gtest.h>

#include "io_test_util.hpp"

#include <fstream>
#include <limits>
#include <string>

namespace {

using t2a_test::format_error_of;

}  // namespace

TEST(JsonFields, TypedAccessNamesThePathAndWhatWasFound) {
  const auto j = nlohmann::json::parse(R"({"a": {"b": [1, "x", null, 4]}, "n": -3, "big": 18446744073709551615,
                                            "s": "text", "t": true})");
  const t2a::io::JsonField root(j, "f.json");
  EXPECT_EQ(root["a"]["b"][0].number(), 1.0);
  EXPECT_EQ(root["s"].string(), "text");
  EXPECT_TRUE(root["t"].boolean());
  EXPECT_EQ(root["n"].integer(-5, 5), -3);
  EXPECT_EQ(root.number_or("missing", 2.5), 2.5);
  EXPECT_EQ(root.string_or("s", "fallback"), "text");
  EXPECT_EQ(format_error_of([&] { root["a"]["b"][1].number(); }), "f.json: a.b[1]: expected a number, found a string");
  EXPECT_EQ(format_error_of([&] { root["a"]["b"][2].string(); }), "f.json: a.b[2]: expected a string, found null");
  EXPECT_EQ(format_error_of([&] { root["a"]["b"][9]; }), "f.json: a.b: has no element 9 (4 elements)");
  EXPECT_EQ(format_error_of([&] { root["a"]["c"]; }), "f.json: a: missing 'c'");
  EXPECT_EQ(format_error_of([&] { root["s"]["x"]; }), "f.json: s: expected an object, found a string");
  EXPECT_EQ(format_error_of([&] { root["a"].size(); }), "f.json: a: expected an array, found an object");
  EXPECT_EQ(format_error_of([&] { root["n"].integer(0, 5); }), "f.json: n: is -3, outside 0..5");
  EXPECT_EQ(format_error_of([&] { root["big"].integer(0, 1000); }),
            "f.json: big: is 18446744073709551615, outside 0..1000");
  EXPECT_EQ(format_error_of([&] { root["s"].integer(0, 5); }), "f.json: s: expected an integer, found a string");
  EXPECT_EQ(format_error_of([&] { root["n"].number(0.0, 0.25); }), "f.json: n: is -3, outside 0..0.25");
  EXPECT_EQ(format_error_of([&] { root["t"].number(); }), "f.json: t: expected a number, found a boolean");
  EXPECT_EQ(format_error_of([&] { root["a"]["b"].numbers(4); }), "f.json: a.b[1]: expected a number, found a string");
  EXPECT_EQ(format_error_of([&] { root["a"]["b"].numbers(3); }), "f.json: a.b: expected an array of 3 numbers");
  EXPECT_EQ(format_error_of([&] { root.boolean_or("s", false); }), "f.json: s: expected a boolean, found a string");
}

TEST(JsonFields, NonFiniteNumbersAreRefused) {
  // The parser refuses 1e400 in a file (read_json_file: FormatError); a value built in code may still be infinite.
  const nlohmann::json j = nlohmann::json::array({std::numeric_limits<double>::infinity()});
  EXPECT_EQ(format_error_of([&] { t2a::io::JsonField(j, "f.json")[0].number(); }),
            "f.json: [0]: must be a finite number");
  const std::string path = ::testing::TempDir() + "/t2a_huge.json";
  std::ofstream(path) << "[1e400]";
  EXPECT_NE(format_error_of([&] { t2a::io::read_json_file(path); }).find("t2a_huge.json: not valid JSON"),
            std::string::npos);
}

TEST(PointsFile, PairsInsideTheImageLoad) {
  const auto points =
      t2a::io::points_from_json(nlohmann::json::parse("[[0, 0], [10.5, 20], [256, 192]]"), {256, 192}, "p.json");
  ASSERT_EQ(points.rows(), 3);
  EXPECT_FLOAT_EQ(points(1, 0), 10.5f);
  EXPECT_FLOAT_EQ(points(2, 1), 192.0f);
  const std::string path = ::testing::TempDir() + "/t2a_points.json";
  std::ofstream(path) << "[[1, 2]]";
  EXPECT_EQ(t2a::io::load_points_json(path, {256, 192}).rows(), 1);
}

TEST(PointsFile, EveryDefectNamesTheEntry) {
  auto error_of = [](const std::string& text) {
    return format_error_of([&] { t2a::io::points_from_json(nlohmann::json::parse(text), {256, 192}, "p.json"); });
  };
  EXPECT_EQ(error_of("{}"), "p.json: expected a non-empty JSON array of [x, y] pairs");
  EXPECT_EQ(error_of("[]"), "p.json: expected a non-empty JSON array of [x, y] pairs");
  EXPECT_EQ(error_of("[[1, 2], [3]]"), "p.json: [1]: expected an [x, y] pair of numbers");
  EXPECT_EQ(error_of("[[1, 2], 7]"), "p.json: [1]: expected an [x, y] pair of numbers");
  EXPECT_EQ(error_of(R"([[1, "2"]])"), "p.json: [0][1]: expected a number, found a string");
  EXPECT_EQ(error_of("[[300, 2]]"), "p.json: [0][0]: is 300, outside 0..256");
  EXPECT_EQ(error_of("[[3, -1]]"), "p.json: [0][1]: is -1, outside 0..192");
  EXPECT_THROW(t2a::io::load_points_json("/nonexistent/p.json", {256, 192}), t2a::IoError);
}
