#include <track2act/io/overlay.hpp>

#include <gtest/gtest.h>

TEST(Overlay, RainbowRunsFromRedToBlue) {
  EXPECT_EQ(t2a::io::rainbow(0.0), (std::array<std::uint8_t, 3>{255, 0, 0}));
  EXPECT_EQ(t2a::io::rainbow(0.5), (std::array<std::uint8_t, 3>{0, 255, 0}));
  EXPECT_EQ(t2a::io::rainbow(1.0), (std::array<std::uint8_t, 3>{0, 0, 255}));
  EXPECT_EQ(t2a::io::rainbow(7.0), t2a::io::rainbow(1.0));  // clamped
}

TEST(Overlay, DrawsEachTrackInItsQueryPointsColour) {
  const t2a::io::Image black(40, 40, 3, 0);
  t2a::Tracks tracks(2, 2, {40, 40});
  tracks.set_point(0, 0, {5.5f, 2.5f});  // near the top: red
  tracks.set_point(0, 1, {25.5f, 2.5f});
  tracks.set_point(1, 0, {5.5f, 38.5f});  // near the bottom: blue-ish
  tracks.set_point(1, 1, {5.5f, 20.5f});
  const auto out = t2a::io::draw_tracks(black, tracks);
  EXPECT_EQ(out.at(15, 2, 0), 255);  // on the first track's line
  EXPECT_EQ(out.at(15, 2, 2), 0);
  EXPECT_GT(out.at(5, 30, 2), 200);  // on the second track's line
  EXPECT_EQ(out.at(30, 30, 0), 0);   // nowhere near a track
  EXPECT_EQ(black.at(15, 2, 0), 0);  // the input is untouched
  // Tracks of another resolution are rescaled onto the image.
  const auto big = t2a::rescaled(tracks, {80, 80});
  EXPECT_EQ(t2a::io::draw_tracks(black, big).at(15, 2, 0), 255);
  EXPECT_THROW(t2a::io::draw_tracks(t2a::io::Image(4, 4, 1), tracks), t2a::InvalidArgument);
}

TEST(Overlay, ContactSheetTilesImagesInAGrid) {
  std::vector<t2a::io::Image> images(5, t2a::io::Image(10, 6, 3, 7));
  const auto sheet = t2a::io::contact_sheet(images, 2);
  EXPECT_EQ(sheet.width, 2 * 14 + 4);
  EXPECT_EQ(sheet.height, 3 * 10 + 4);
  EXPECT_EQ(sheet.at(4, 4, 0), 7);    // first image
  EXPECT_EQ(sheet.at(2, 2, 0), 255);  // the gap
  images.push_back(t2a::io::Image(3, 3, 3));
  EXPECT_THROW(t2a::io::contact_sheet(images, 2), t2a::InvalidArgument);
}
