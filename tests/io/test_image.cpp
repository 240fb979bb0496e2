#include <track2act/io/image.hpp>

#include <gtest/gtest.h>

#include "io_test_util.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>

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
  // Depth quantised to 8 bits is not depth: an 8-bit PNG is refused by the 16-bit loader.
  try {
    t2a::io::load_image16(path);
    FAIL() << "no error";
  } catch (const t2a::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("16-bit single-channel PNG, found 8-bit with 3 channels"), std::string::npos)
        << e.what();
  }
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
  std::vector<std::uint8_t> png = {0x89, 'P',  'N',  'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R', 0,
                                   1,    0x86, 0xa0, 0,   1,    0x86, 0xa0, 8,    2, 0, 0, 0,  0,   0,   0,   0};
  try {
    t2a::io::decode_image(png.data(), png.size(), 3, "huge.png");
    FAIL() << "no error";
  } catch (const t2a::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("huge.png"), std::string::npos) << e.what();
  }
}

namespace {

std::vector<std::uint8_t> file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  EXPECT_TRUE(f) << path;
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

using t2a_test::format_error_of;

void append_bytes(void* context, void* data, int size) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(context);
  out->insert(out->end(), static_cast<std::uint8_t*>(data), static_cast<std::uint8_t*>(data) + size);
}

t2a::io::Image gradient(int w, int h) {
  t2a::io::Image image(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) image.at(x, y, c) = static_cast<std::uint8_t>(4 * x + 8 * y + 60 * c);
  return image;
}

std::vector<std::uint8_t> encoded(const t2a::io::Image& image, const char* format) {
  std::vector<std::uint8_t> out;
  const std::string f = format;
  if (f == "jpg") stbi_write_jpg_to_func(append_bytes, &out, image.width, image.height, 3, image.pixels.data(), 90);
  if (f == "png")
    stbi_write_png_to_func(append_bytes, &out, image.width, image.height, 3, image.pixels.data(), image.width * 3);
  if (f == "bmp") stbi_write_bmp_to_func(append_bytes, &out, image.width, image.height, 3, image.pixels.data());
  if (f == "tga") stbi_write_tga_to_func(append_bytes, &out, image.width, image.height, 3, image.pixels.data());
  return out;
}

const std::string kData = T2A_TEST_DATA_DIR;
const std::string kCorpus = T2A_FUZZ_CORPUS_DIR;

}  // namespace

TEST(Image, SixteenBitDepthPngIsReadExactly) {
  const auto depth = t2a::io::load_image16(kData + "/io/depth16.png", {4, 3});
  ASSERT_EQ(depth.width, 4);
  ASSERT_EQ(depth.height, 3);
  ASSERT_EQ(depth.channels, 1);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 4; ++x) EXPECT_EQ(depth.at(x, y), (x == 3 && y == 2) ? 65535 : 1000 * y + 250 * x + 7);
  EXPECT_NE(format_error_of([] {
              t2a::io::load_image16(kData + "/io/rgb16.png");
            }).find("rgb16.png: a depth image must be a 16-bit single-channel PNG, found 16-bit with 3 channels"),
            std::string::npos);
}

TEST(Image, JpegIsReadAndOtherFormatsAreRefusedBySignature) {
  const auto image = gradient(16, 8);
  const auto jpg = encoded(image, "jpg");
  const auto back = t2a::io::decode_image(jpg.data(), jpg.size(), 3, "camera.jpg");
  EXPECT_EQ(back.size(), image.size());
  double error = 0;
  for (size_t i = 0; i < image.pixels.size(); ++i)
    error = std::max(error, std::abs(double(back.pixels[i]) - image.pixels[i]));
  EXPECT_LT(error, 24.0);  // lossy, but the same picture
  EXPECT_NE(format_error_of([&] {
              t2a::io::decode_image16(jpg.data(), jpg.size(), "camera.jpg");
            }).find("camera.jpg: a depth image must be a 16-bit PNG, found JPEG"),
            std::string::npos);
  // stb decodes BMP and TGA, but no camera sends them: refused before any decoder runs.
  for (const char* format : {"bmp", "tga"}) {
    const auto bytes = encoded(image, format);
    const std::string e = format_error_of([&] { t2a::io::decode_image(bytes.data(), bytes.size(), 3, "x.png"); });
    EXPECT_NE(e.find("x.png: not a PNG or JPEG image (starts with bytes "), std::string::npos) << format << ": " << e;
  }
}

TEST(Image, TheSizeAskedForIsCheckedBeforeDecoding) {
  const auto png = encoded(gradient(16, 8), "png");
  EXPECT_EQ(t2a::io::decode_image(png.data(), png.size(), 3, "a.png", {16, 8}).width, 16);
  EXPECT_NE(format_error_of([&] {
              t2a::io::decode_image(png.data(), png.size(), 3, "a.png", {640, 480});
            }).find("a.png: image of 16x8 pixels, expected 640x480"),
            std::string::npos);
}

TEST(Image, TruncatedAndForgedPngsAreFormatErrors) {
  const auto png = encoded(gradient(16, 8), "png");
  for (size_t n : {size_t{8}, size_t{20}, size_t{33}, png.size() / 2, png.size() - 12}) {
    const std::string e = format_error_of([&] { t2a::io::decode_image(png.data(), n, 3, "cut.png"); });
    EXPECT_NE(e.find("cut.png: "), std::string::npos) << n << " bytes: " << e;
  }
  // IHDR claiming 4000 x 4000 RGB in a 33-byte file: deflate cannot expand that far, refused before allocating.
  std::vector<std::uint8_t> forged = {0x89, 'P',  'N',  'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R', 0,
                                      0,    0x0f, 0xa0, 0,   0,    0x0f, 0xa0, 8,    2, 0, 0, 0,  0,   0,   0,   0};
  EXPECT_NE(format_error_of([&] {
              t2a::io::decode_image(forged.data(), forged.size(), 3, "forged.png");
            }).find("forged.png: a PNG of 33 bytes cannot hold 4000x4000 pixels"),
            std::string::npos);
}

// The files that crashed the loaders before (fuzz/corpus holds them as regression inputs).
TEST(ImageRegressions, PgmNamedPngIsRefusedBeforeStbSeesIt) {
  const auto bytes = file_bytes(kCorpus + "/image/pgm-named-png-segfaults-stb.png");
  EXPECT_EQ(format_error_of([&] { t2a::io::decode_image(bytes.data(), bytes.size(), 3, "init.png"); }),
            "init.png: not a PNG or JPEG image (starts with bytes 50 35 35 35); only PNG and JPEG are read");
}

TEST(ImageRegressions, PpmHeaderGivenToTheDepthLoaderIsRefused) {
  const auto bytes = file_bytes(kCorpus + "/image16/ppm-overflows-decode_image16.bin");
  EXPECT_EQ(format_error_of([&] { t2a::io::decode_image16(bytes.data(), bytes.size(), "depth.png"); }),
            "depth.png: not a PNG or JPEG image (starts with bytes 50 36 36 36); only PNG and JPEG are read");
}

TEST(ImageRegressions, PngChunksDeclaredPastTheEndOfTheFileAreRefusedBeforeStbAllocates) {
  // Found by fuzzing: an IDAT chunk declaring ~800 MB in a 76-byte file made stb allocate that much.
  const auto png = file_bytes(kCorpus + "/image/png-chunk-length-past-end-oom.png");
  EXPECT_NE(format_error_of([&] {
              t2a::io::decode_image(png.data(), png.size(), 3, "a.png");
            }).find("a.png: corrupt PNG: chunk '"),
            std::string::npos);
  const auto png16 = file_bytes(kCorpus + "/image16/png16-chunk-length-past-end-oom.png");
  EXPECT_NE(format_error_of([&] {
              t2a::io::decode_image16(png16.data(), png16.size(), "d.png");
            }).find("past the end of the file"),
            std::string::npos);
}

TEST(ImageRegressions, ForgedJpegHuffmanTableIsALibjpegError) {
  // Found by fuzzing: stb's JPEG decoder indexed past its Huffman table on this file; libjpeg-turbo refuses it.
  const auto jpg = file_bytes(kCorpus + "/image/jpeg-huffman-table-overruns-stb.jpg");
  const std::string e = format_error_of([&] { t2a::io::decode_image(jpg.data(), jpg.size(), 3, "cam.jpg"); });
  EXPECT_EQ(e.rfind("cam.jpg: unreadable JPEG header (", 0), 0u) << e;
}

TEST(Image, BombsAndShortIdatStreamsAreRefused) {
  // A 1 x 1 PNG whose IDAT inflates to 1 MB: stopped at the bound (the pixels need 2 bytes), not inflated.
  const auto bomb = file_bytes(kData + "/io/bomb.png");
  EXPECT_EQ(format_error_of([&] { t2a::io::decode_image(bomb.data(), bomb.size(), 1, "b.png"); }),
            "b.png: corrupt PNG: the IDAT stream is not valid zlib data, or inflates past what the image needs");
  // The 4 x 3 depth fixture with its IHDR claiming 8 x 3: the stream holds too few rows.
  auto depth = file_bytes(kData + "/io/depth16.png");
  depth[19] = 8;  // width (big-endian, bytes 16..19)
  EXPECT_EQ(format_error_of([&] { t2a::io::decode_image16(depth.data(), depth.size(), "d.png"); }),
            "d.png: corrupt PNG: the IDAT stream holds 27 bytes, the image needs 51");
}

TEST(ImageRegressions, AnEmptyFirstIdatChunkIsRefused) {
  // Found by fuzzing: stb copied the empty chunk into a buffer it had not allocated yet (UBSan: memcpy to null).
  const auto png = file_bytes(kCorpus + "/image16/png-empty-first-idat-ubsan.png");
  EXPECT_EQ(format_error_of([&] { t2a::io::decode_image16(png.data(), png.size(), "d.png"); }),
            "d.png: corrupt PNG: an empty IDAT chunk before the image data");
}
