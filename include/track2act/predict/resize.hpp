// Image resizing as PIL's Image.resize with its default filter for RGB images (BICUBIC in Pillow >= 7; the
// reference resized its inputs this way, docs/design.md §3). This reproduces Pillow's ImagingResample for 8-bit images
// exactly as far as checked (tests/data/diffusion/resize_ref.safetensors, written with Pillow 9.4):
// separable, horizontal pass first, then vertical, each rounded to 8 bits; cubic convolution with a = -0.5, the
// support (2 input pixels) scaled by the downscale factor (antialiasing), sample centres at (i + 0.5) * scale,
// window [int(c - support + 0.5), int(c + support + 0.5)) clipped to the image, weights normalised to sum 1 in
// double and quantised to 22-bit fixed point, accumulation starting at 2^21, clipped to 0..255. A pass whose
// size does not change is skipped.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace t2a::predict {

namespace detail {

inline double pil_bicubic(double x) {
  const double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
  if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
  return 0.0;
}

constexpr int kPrecisionBits = 32 - 8 - 2;

struct ResampleCoeffs {
  int ksize = 0;
  std::vector<int> bounds;      // (xmin, count) per output
  std::vector<std::int32_t> k;  // ksize per output
};

inline ResampleCoeffs pil_coeffs(int in_size, int out_size) {
  const double scale = static_cast<double>(in_size) / out_size;
  const double filterscale = scale < 1.0 ? 1.0 : scale;
  const double support = 2.0 * filterscale;
  ResampleCoeffs c;
  c.ksize = static_cast<int>(std::ceil(support)) * 2 + 1;
  c.bounds.resize(2 * static_cast<std::size_t>(out_size));
  c.k.assign(static_cast<std::size_t>(out_size) * static_cast<std::size_t>(c.ksize), 0);
  std::vector<double> w(static_cast<std::size_t>(c.ksize));
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = (xx + 0.5) * scale;
    const double ss = 1.0 / filterscale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    double ww = 0.0;
    for (int x = 0; x < xmax; ++x) {
      w[static_cast<std::size_t>(x)] = pil_bicubic((x + xmin - center + 0.5) * ss);
      ww += w[static_cast<std::size_t>(x)];
    }
    for (int x = 0; x < xmax; ++x) {
      double v = w[static_cast<std::size_t>(x)];
      if (ww != 0.0) v /= ww;
      const double scaled = v * (1 << kPrecisionBits);
      c.k[static_cast<std::size_t>(xx) * static_cast<std::size_t>(c.ksize) + static_cast<std::size_t>(x)] =
          static_cast<std::int32_t>(v < 0 ? -0.5 + scaled : 0.5 + scaled);
    }
    c.bounds[2 * static_cast<std::size_t>(xx)] = xmin;
    c.bounds[2 * static_cast<std::size_t>(xx) + 1] = xmax;
  }
  return c;
}

inline std::uint8_t clip8(std::int32_t in) {
  if (in >= (1 << kPrecisionBits) << 8) return 255;
  if (in <= 0) return 0;
  return static_cast<std::uint8_t>(in >> kPrecisionBits);
}

}  // namespace detail

// `in` resized to width x height as PIL's Image.resize((width, height)) (BICUBIC) does it; any channel count.
inline io::Image resize_like_pil(const io::Image& in, int width, int height) {
  if (in.empty() || in.width <= 0 || in.height <= 0) throw InvalidArgument("resize_like_pil: empty image");
  if (width <= 0 || height <= 0) {
    throw InvalidArgument("resize_like_pil: target size must be positive, got " + std::to_string(width) + "x" +
                          std::to_string(height));
  }
  const int ch = in.channels;
  io::Image cur = in;
  if (width != in.width) {
    const auto c = detail::pil_coeffs(in.width, width);
    io::Image out(width, in.height, ch);
    for (int y = 0; y < in.height; ++y) {
      for (int xx = 0; xx < width; ++xx) {
        const int xmin = c.bounds[2 * static_cast<std::size_t>(xx)], n = c.bounds[2 * static_cast<std::size_t>(xx) + 1];
        const std::int32_t* k = c.k.data() + static_cast<std::size_t>(xx) * static_cast<std::size_t>(c.ksize);
        for (int cc = 0; cc < ch; ++cc) {
          std::int32_t ss = 1 << (detail::kPrecisionBits - 1);
          for (int x = 0; x < n; ++x) ss += static_cast<std::int32_t>(cur.at(xmin + x, y, cc)) * k[x];
          out.at(xx, y, cc) = detail::clip8(ss);
        }
      }
    }
    cur = std::move(out);
  }
  if (height != in.height) {
    const auto c = detail::pil_coeffs(in.height, height);
    io::Image out(cur.width, height, ch);
    for (int yy = 0; yy < height; ++yy) {
      const int ymin = c.bounds[2 * static_cast<std::size_t>(yy)], n = c.bounds[2 * static_cast<std::size_t>(yy) + 1];
      const std::int32_t* k = c.k.data() + static_cast<std::size_t>(yy) * static_cast<std::size_t>(c.ksize);
      for (int x = 0; x < cur.width; ++x) {
        for (int cc = 0; cc < ch; ++cc) {
          std::int32_t ss = 1 << (detail::kPrecisionBits - 1);
          for (int y = 0; y < n; ++y) ss += static_cast<std::int32_t>(cur.at(x, ymin + y, cc)) * k[y];
          out.at(x, yy, cc) = detail::clip8(ss);
        }
      }
    }
    cur = std::move(out);
  }
  return cur;
}

// An interleaved 8-bit image as planar float (channels, h, w), values 0..255 (no mean/std normalisation).
inline std::vector<float> to_planar_float(const io::Image& im) {
  std::vector<float> out(static_cast<std::size_t>(im.channels) * static_cast<std::size_t>(im.width) *
                         static_cast<std::size_t>(im.height));
  const std::size_t plane = static_cast<std::size_t>(im.width) * static_cast<std::size_t>(im.height);
  for (std::size_t i = 0; i < plane; ++i) {
    for (int c = 0; c < im.channels; ++c) {
      out[static_cast<std::size_t>(c) * plane + i] =
          static_cast<float>(im.pixels[i * static_cast<std::size_t>(im.channels) + static_cast<std::size_t>(c)]);
    }
  }
  return out;
}

}  // namespace t2a::predict
