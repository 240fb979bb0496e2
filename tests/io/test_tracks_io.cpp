#include <track2act/io/tracks_io.hpp>

#include <gtest/gtest.h>

#include <string>

namespace {

t2a::Tracks sample_tracks() {
  t2a::Tracks tracks(3, 4, {640, 480});
  for (int p = 0; p < 3; ++p)
    for (int t = 0; t < 4; ++t) tracks.set_point(p, t, {1.5f * p + 0.25f * t, 400.0f - 7.0f * p * t});
  tracks.set_visible(2, 3, false);
  return tracks;
}

void expect_same(const t2a::Tracks& a, const t2a::Tracks& b) {
  EXPECT_EQ(a.image_size(), b.image_size());
  EXPECT_EQ(a.num_points(), b.num_points());
  EXPECT_EQ(a.horizon(), b.horizon());
  EXPECT_EQ(a.data(), b.data());
  EXPECT_EQ(a.visibility(), b.visibility());
}

void expect_json_error(const std::string& text, const std::string& fragment) {
  try {
    t2a::io::tracks_from_json(nlohmann::json::parse(text), "in.json");
    ADD_FAILURE() << "no error for " << text;
  } catch (const t2a::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(TracksIo, JsonRoundTripIsExact) {
  const auto tracks = sample_tracks();
  const auto j = t2a::io::tracks_to_json(tracks);
  EXPECT_EQ(j["tracks"].size(), 3u);
  EXPECT_EQ(j["tracks"][1][2][0], tracks.x(1, 2));
  EXPECT_EQ(j["image_size"]["width"], 640);
  expect_same(t2a::io::tracks_from_json(j), tracks);

  const std::string path = ::testing::TempDir() + "/t2a_tracks.json";
  t2a::io::save_tracks_json(tracks, path);
  expect_same(t2a::io::load_tracks_json(path), tracks);
}

TEST(TracksIo, SafetensorsRoundTripIsExact) {
  const auto tracks = sample_tracks();
  t2a::io::SafeTensorsWriter w;
  t2a::io::add_tracks(w, tracks, "pred.");
  const auto file = t2a::io::SafeTensors::from_bytes(w.serialize());
  file.expect_shape("pred.tracks", {3, 4, 2});
  expect_same(t2a::io::read_tracks(file, "pred."), tracks);
  EXPECT_THROW(t2a::io::read_tracks(file, ""), t2a::NotFoundError);
}

TEST(TracksIo, BadJsonNamesTheField) {
  expect_json_error("[]", "not a JSON object");
  expect_json_error(R"({"tracks": []})", "in.json: missing 'image_size'");
  expect_json_error(R"({"image_size": {"width": 0, "height": 5}, "tracks": []})",
                    "image_size.width: is 0, outside 1..1048576");
  expect_json_error(R"({"image_size": {"width": 4.5, "height": 5}, "tracks": []})",
                    "image_size.width: expected an integer");
  expect_json_error(R"({"image_size": {"width": 4, "height": 5}})", "in.json: missing 'tracks'");
  expect_json_error(R"({"image_size": {"width": 4, "height": 5}, "tracks": [[[1, 2]], [[1, 2], [3, 4]]]})",
                    "in.json: tracks[1]: must hold 1 steps");
  expect_json_error(R"({"image_size": {"width": 4, "height": 5}, "tracks": [[[1, "a"]]]})",
                    "in.json: tracks[0][0][1]: expected a number, found a string");
  expect_json_error(R"({"image_size": {"width": 4, "height": 5}, "tracks": [[[1, 1e300]]]})", "not finite");
  expect_json_error(R"({"image_size": {"width": 4, "height": 5}, "tracks": [[[1, 2]]], "visibility": [[1]]})",
                    "in.json: visibility[0][0]: expected a boolean, found a number");
  expect_json_error(R"({"format": "other", "image_size": {"width": 4, "height": 5}, "tracks": []})", "format");
}

TEST(TracksIo, MissingFilesAreIoErrors) {
  EXPECT_THROW(t2a::io::load_tracks_json("/nonexistent/tracks.json"), t2a::IoError);
}
