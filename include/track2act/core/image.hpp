// Images as plain pixel buffers: 8-bit (RGB, gray, RGBA) and 16-bit single-channel (depth), row-major with
// interleaved channels. Holding pixels needs no decoder: io/image.hpp reads and writes files (PNG, JPEG).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/types.hpp>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace t2a {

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

// The names under which the image type was first published (t2a::io::Image): kept, so io:: code works unchanged.
namespace io {
using t2a::BasicImage;
using t2a::Image;
using t2a::Image16;
}  // namespace io

}  // namespace t2a
