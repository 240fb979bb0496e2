// 8-bit images (RGB, gray, RGBA; row-major, interleaved channels) and 16-bit single-channel images
// (depth PNGs) loaded with stb_image and written as PNG with stb_image_write (Debian's libstb).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/types.hpp>

#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace t2a::io {

// Pixels of type T, row-major with interleaved channels: pixel (x, y) channel c at (y * width + x) * channels + c.
template <class T>
struct BasicImage {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<T> pixels;

  BasicImage() = default;
  BasicImage(int w, int h, int c, T fill = T{}) : width(w), height(h), channels(c) {
    if (w <= 0 || h <= 0 || c <= 0) {
      throw InvalidArgument("image: dimensions must be positive, got " + std::to_string(w) + "x" + std::to_string(h) +
                            "x" + std::to_string(c));
    }
    pixels.assign(static_cast<size_t>(w) * static_cast<size_t>(h) * static_cast<size_t>(c), fill);
  }
  ImageSize size() const { return {width, height}; }
  bool empty() const { return pixels.empty(); }
  T& at(int x, int y, int c = 0) { return pixels[(static_cast<size_t>(y) * width + x) * channels + c]; }
  T at(int x, int y, int c = 0) const { return pixels[(static_cast<size_t>(y) * width + x) * channels + c]; }
};

using Image = BasicImage<std::uint8_t>;     // RGB / gray / RGBA, 0..255
using Image16 = BasicImage<std::uint16_t>;  // e.g. depth in millimetres

namespace detail {

// Images larger than this on a side are refused before decoding (a hostile header could ask for
// gigabytes). 16384 covers every camera this library meets.
constexpr int kMaxImageSide = 16384;

inline std::vector<std::uint8_t> read_file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw IoError(path + ": cannot open");
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

inline void check_decodable(const std::uint8_t* data, size_t size, const std::string& source) {
  if (size == 0) throw FormatError(source + ": empty file, not an image");
  if (size > static_cast<size_t>(INT32_MAX)) throw FormatError(source + ": file too large for an image");
  int w = 0, h = 0, c = 0;
  if (!stbi_info_from_memory(data, static_cast<int>(size), &w, &h, &c)) {
    throw FormatError(source + ": not a readable image (" + stbi_failure_reason() + ")");
  }
  if (w <= 0 || h <= 0 || w > kMaxImageSide || h > kMaxImageSide) {
    throw FormatError(source + ": image of " + std::to_string(w) + "x" + std::to_string(h) +
                      " pixels is outside 1.." + std::to_string(kMaxImageSide) + " per side");
  }
}

}  // namespace detail

// Decodes PNG, JPEG, BMP, ... from memory into `channels` (1 gray, 3 RGB, 4 RGBA) 8-bit channels.
inline Image decode_image(const std::uint8_t* data, size_t size, int channels = 3,
                          const std::string& source = "<memory>") {
  if (channels < 1 || channels > 4) throw InvalidArgument("decode_image: channels must be 1..4");
  detail::check_decodable(data, size, source);
  int w = 0, h = 0, c = 0;
  std::uint8_t* p = stbi_load_from_memory(data, static_cast<int>(size), &w, &h, &c, channels);
  if (p == nullptr) throw FormatError(source + ": cannot decode image (" + stbi_failure_reason() + ")");
  Image image(w, h, channels);
  std::copy(p, p + image.pixels.size(), image.pixels.begin());
  stbi_image_free(p);
  return image;
}

inline Image load_image(const std::string& path, int channels = 3) {
  const auto bytes = detail::read_file_bytes(path);
  return decode_image(bytes.data(), bytes.size(), channels, path);
}

// Decodes a 16-bit single-channel image (a depth PNG); 8-bit inputs are widened.
inline Image16 decode_image16(const std::uint8_t* data, size_t size, const std::string& source = "<memory>") {
  detail::check_decodable(data, size, source);
  int w = 0, h = 0, c = 0;
  std::uint16_t* p = stbi_load_16_from_memory(data, static_cast<int>(size), &w, &h, &c, 1);
  if (p == nullptr) throw FormatError(source + ": cannot decode image (" + stbi_failure_reason() + ")");
  Image16 image(w, h, 1);
  std::copy(p, p + image.pixels.size(), image.pixels.begin());
  stbi_image_free(p);
  return image;
}

inline Image16 load_image16(const std::string& path) {
  const auto bytes = detail::read_file_bytes(path);
  return decode_image16(bytes.data(), bytes.size(), path);
}

// Writes an 8-bit image as PNG.
inline void save_png(const Image& image, const std::string& path) {
  if (image.empty() || image.channels < 1 || image.channels > 4 ||
      image.pixels.size() != static_cast<size_t>(image.width) * image.height * image.channels) {
    throw InvalidArgument(path + ": cannot write an empty or inconsistent image as PNG");
  }
  if (!stbi_write_png(path.c_str(), image.width, image.height, image.channels, image.pixels.data(),
                      image.width * image.channels)) {
    throw IoError(path + ": cannot write PNG");
  }
}

}  // namespace t2a::io
