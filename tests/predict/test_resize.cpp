#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include <track2act/io/safetensors.hpp>
#include <track2act/predict/resize.hpp>

namespace {

TEST(Resize, MatchesPillowBicubicExactly) {
  const auto ref = t2a::io::SafeTensors::open(std::string(T2A_TEST_DATA_DIR) + "/diffusion/resize_ref.safetensors");
  for (const std::string name : {"down", "up", "wide"}) {
    const auto& shape = ref.info(name + ".input").shape;  // (H, W, 3)
    const auto in = ref.to_double(name + ".input");
    t2a::io::Image im(static_cast<int>(shape[1]), static_cast<int>(shape[0]), 3);
    for (std::size_t i = 0; i < in.size(); ++i) im.pixels[i] = static_cast<std::uint8_t>(in[i]);
    const auto out = t2a::predict::resize_like_pil(im, 128, 128);
    const auto expected = ref.to_double(name + ".output");
    ASSERT_EQ(out.pixels.size(), expected.size());
    int worst = 0, differing = 0;
    for (std::size_t i = 0; i < expected.size(); ++i) {
      const int d = std::abs(static_cast<int>(out.pixels[i]) - static_cast<int>(expected[i]));
      worst = std::max(worst, d);
      differing += d != 0;
    }
    std::printf("[ resize ] %s %dx%d -> 128x128: %d values differ from Pillow, max %d\n", name.c_str(), im.width,
                im.height, differing, worst);
    EXPECT_EQ(worst, 0) << name;
  }
}

TEST(Resize, SameSizeIsIdentityAndBadSizesThrow) {
  t2a::io::Image im(128, 128, 3, 77);
  im.at(5, 7, 1) = 200;
  EXPECT_EQ(t2a::predict::resize_like_pil(im, 128, 128).pixels, im.pixels);
  EXPECT_THROW(t2a::predict::resize_like_pil(im, 0, 128), t2a::InvalidArgument);
  EXPECT_THROW(t2a::predict::resize_like_pil(t2a::io::Image{}, 128, 128), t2a::InvalidArgument);
}

}  // namespace
