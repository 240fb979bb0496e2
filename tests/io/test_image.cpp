#include <track2act/io/image.hpp>

#include <gtest/gtest.h>

#include <string>
#include <vector>

TEST(Image, PngRoundTripIsExact) {
  t2a::io::Image image(5, 3, 3);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x)
      for (int c = 0; c < 3; ++c) image.at(x, y, c) = static_cast<std::uint8_t>(40 * x + 17 * y + 90 * c);
  const std::string path = ::testing::TempDir() + "/t2a_image.png";
  t2a::io::save_png(image, path);
  const auto back = t2a::io::load_image(path, 3);
  EXPECT_EQ(back.width, 5);
  EXPECT_EQ(back.height, 3);
  EXPECT_EQ(back.pixels, image.pixels);
  const auto gray = t2a::io::load_image(path, 1);
  EXPECT_EQ(gray.channels, 1);
  const auto wide = t2a::io::load_image16(path);  // 8-bit data widened to 16 bits
  EXPECT_EQ(wide.width, 5);
}

TEST(Image, BadInputIsAClearError) {
  EXPECT_THROW(t2a::io::load_image("/nonexistent/image.png"), t2a::IoError);
  const std::vector<std::uint8_t> junk = {'n', 'o', 't', ' ', 'a', 'n', ' ', 'i', 'm', 'a', 'g', 'e'};
  EXPECT_THROW(t2a::io::decode_image(junk.data(), junk.size()), t2a::FormatError);
  EXPECT_THROW(t2a::io::decode_image(junk.data(), 0), t2a::FormatError);
  EXPECT_THROW(t2a::io::decode_image(junk.data(), junk.size(), 7), t2a::InvalidArgument);
  EXPECT_THROW(t2a::io::save_png(t2a::io::Image{}, ::testing::TempDir() + "/empty.png"), t2a::InvalidArgument);
}

TEST(Image, RefusesHugeDimensionsBeforeDecoding) {
  // A valid PNG signature and IHDR claiming 100000 x 100000 pixels, with no image data.
  std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R',
                                   0, 1, 0x86, 0xa0, 0, 1, 0x86, 0xa0, 8, 2, 0, 0, 0, 0, 0, 0, 0};
  try {
    t2a::io::decode_image(png.data(), png.size(), 3, "huge.png");
    FAIL() << "no error";
  } catch (const t2a::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("huge.png"), std::string::npos) << e.what();
  }
}
