// 8-bit images (RGB, gray, RGBA; row-major, interleaved channels) and 16-bit single-channel images
// (depth PNGs), read from PNG (stb_image, after a structural check of our own) or JPEG (libjpeg-turbo) only,
// and written as PNG with stb_image_write (Debian's libstb).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/types.hpp>
#include <track2act/io/jpeg_decode.hpp>

#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace t2a::io {

// The image type (BasicImage, Image, Image16) lives in core/image.hpp: holding pixels needs no decoder.

// The formats the project reads, recognised by their signature bytes before any decoder runs: PNG for
// colour and 16-bit depth, JPEG where a robot delivers it (e.g. Spot's cameras). Anything else stb could
// decode (PNM, BMP, GIF, PSD, HDR, TGA, PIC) is refused: those decoders are not what a camera sends, and
// they are where hostile files crashed before.
enum class ImageFormat { kPng, kJpeg, kUnknown };

inline const char* to_string(ImageFormat f) {
  switch (f) {
    case ImageFormat::kPng: return "PNG";
    case ImageFormat::kJpeg: return "JPEG";
    case ImageFormat::kUnknown: return "unknown";
  }
  return "?";
}

inline ImageFormat sniff_image_format(const std::uint8_t* data, size_t size) {
  static constexpr std::uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (size >= 8 && std::equal(kPng, kPng + 8, data)) return ImageFormat::kPng;
  if (size >= 3 && data[0] == 0xff && data[1] == 0xd8 && data[2] == 0xff) return ImageFormat::kJpeg;
  return ImageFormat::kUnknown;
}

// What a file's header says, checked before anything is decoded.
struct ImageInfo {
  ImageFormat format = ImageFormat::kUnknown;
  int width = 0;
  int height = 0;
  int channels = 0;  // as stored: 1 gray, 2 gray + alpha, 3 RGB, 4 RGBA
  int bits_per_channel = 8;
};

namespace detail {

// Images larger than this on a side, or in all, are refused before decoding (a hostile header could ask for
// gigabytes). 16384 per side and 40 megapixels cover every camera this library meets.
constexpr int kMaxImageSide = 16384;
constexpr long long kMaxImagePixels = 40LL * 1000 * 1000;
// Deflate expands at most 1032:1, so a PNG cannot hold more pixel bytes than that many times its size:
// a larger claim is a forged header, refused before stb allocates for it.
constexpr long long kMaxPngExpansion = 1100;

inline std::vector<std::uint8_t> read_file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw IoError(path + ": cannot open");
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

inline std::string describe_signature(const std::uint8_t* data, size_t size) {
  static const char* kHex = "0123456789abcdef";
  std::string s;
  for (size_t i = 0; i < std::min<size_t>(size, 4); ++i) {
    s += i ? " " : "";
    s += kHex[data[i] >> 4];
    s += kHex[data[i] & 15];
  }
  return s.empty() ? "nothing" : "bytes " + s;
}

inline std::uint32_t big_endian32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}

// Bytes of a PNG's filtered image data: one filter byte per row plus the packed samples, per Adam7 pass when
// interlaced.
inline long long png_raw_bytes(long long w, long long h, int samples, int depth, bool interlaced) {
  auto bytes = [&](long long pw, long long ph) {
    return (pw == 0 || ph == 0) ? 0 : ph * (1 + (pw * samples * depth + 7) / 8);
  };
  if (!interlaced) return bytes(w, h);
  static constexpr int kPass[7][4] = {{0, 0, 8, 8}, {4, 0, 8, 8}, {0, 4, 4, 8}, {2, 0, 4, 4},
                                      {0, 2, 2, 4}, {1, 0, 2, 2}, {0, 1, 1, 2}};
  long long total = 0;
  for (const auto& p : kPass) total += bytes((w - p[0] + p[2] - 1) / p[2], (h - p[1] + p[3] - 1) / p[3]);
  return total;
}

// Walks a PNG's chunks before stb decodes it, so that stb only ever sees a well-formed file: every chunk
// lies inside the file (stb allocates a chunk's declared length before reading it), IHDR comes first with
// a valid depth and colour type, IDAT data is there, IEND ends it, and the IDAT stream inflates into no
// more than the image needs (a bounded inflate: a decompression bomb stops at the bound).
inline void check_png_structure(const std::uint8_t* data, size_t size, const std::string& source) {
  auto fail = [&](const std::string& what) { throw FormatError(source + ": corrupt PNG: " + what); };
  size_t at = 8;
  int width = 0, height = 0, depth = 0, colour = 0, interlace = 0;
  std::vector<std::uint8_t> idat;
  bool seen_iend = false;
  for (int index = 0; !seen_iend; ++index) {
    if (size - at < 12) fail("the file ends inside a chunk header (no IEND)");
    const std::uint32_t length = big_endian32(data + at);
    const std::string type(reinterpret_cast<const char*>(data + at + 4), 4);
    if (length > size - at - 12) {
      fail("chunk '" + type + "' declares " + std::to_string(length) + " bytes, past the end of the file");
    }
    const std::uint8_t* body = data + at + 8;
    if (index == 0) {
      if (type != "IHDR" || length != 13) fail("the first chunk is not a 13-byte IHDR");
      width = static_cast<int>(std::min<std::uint32_t>(big_endian32(body), INT32_MAX));
      height = static_cast<int>(std::min<std::uint32_t>(big_endian32(body + 4), INT32_MAX));
      depth = body[8];
      colour = body[9];
      interlace = body[12];
      const bool depth_ok = (colour == 0 && (depth == 1 || depth == 2 || depth == 4 || depth == 8 || depth == 16)) ||
                            (colour == 3 && (depth == 1 || depth == 2 || depth == 4 || depth == 8)) ||
                            ((colour == 2 || colour == 4 || colour == 6) && (depth == 8 || depth == 16));
      if (!depth_ok) fail("bit depth " + std::to_string(depth) + " with colour type " + std::to_string(colour));
      if (interlace > 1) fail("unknown interlace method " + std::to_string(interlace));
    } else if (type == "IDAT") {
      // stb copies a chunk into its buffer before it has one: an empty first IDAT is memcpy to a null pointer.
      if (length == 0 && idat.empty()) fail("an empty IDAT chunk before the image data");
      idat.insert(idat.end(), body, body + length);
    } else if (type == "IEND") {
      seen_iend = true;
    }
    at += 12 + length;
  }
  if (idat.empty()) fail("no IDAT data");
  if (idat.size() > static_cast<size_t>(INT32_MAX)) fail("IDAT data too large");
  const int samples = colour == 0 ? 1 : colour == 2 ? 3 : colour == 3 ? 1 : colour == 4 ? 2 : 4;
  const long long needed = png_raw_bytes(width, height, samples, depth, interlace == 1);
  // stb accepts trailing zeros after the rows (some writers pad); a little slack, no more.
  const long long bound = needed + needed / 8 + 1024;
  if (bound > INT32_MAX) fail("image too large");
  std::vector<char> raw(static_cast<size_t>(bound));
  const int inflated = stbi_zlib_decode_buffer(
      raw.data(), static_cast<int>(bound), reinterpret_cast<const char*>(idat.data()), static_cast<int>(idat.size()));
  if (inflated < 0) fail("the IDAT stream is not valid zlib data, or inflates past what the image needs");
  if (inflated < needed) {
    fail("the IDAT stream holds " + std::to_string(inflated) + " bytes, the image needs " + std::to_string(needed));
  }
}

}  // namespace detail

// Reads and checks an image's header: PNG or JPEG by signature, dimensions in bounds. FormatError naming
// `source` and what was found otherwise.
inline ImageInfo probe_image(const std::uint8_t* data, size_t size, const std::string& source = "<memory>") {
  if (size == 0) throw FormatError(source + ": empty file, not an image");
  if (size > static_cast<size_t>(INT32_MAX)) throw FormatError(source + ": file too large for an image");
  ImageInfo info;
  info.format = sniff_image_format(data, size);
  if (info.format == ImageFormat::kUnknown) {
    throw FormatError(source + ": not a PNG or JPEG image (starts with " + detail::describe_signature(data, size) +
                      "); only PNG and JPEG are read");
  }
  const int n = static_cast<int>(size);
  if (info.format == ImageFormat::kJpeg) {
    detail::JpegHeader header;
    const std::string error = detail::jpeg_decode(data, size, 0, header, nullptr);
    if (!error.empty()) throw FormatError(source + ": unreadable JPEG header (" + error + ")");
    info.width = header.width;
    info.height = header.height;
    info.channels = header.channels;
  } else {
    if (!stbi_info_from_memory(data, n, &info.width, &info.height, &info.channels)) {
      throw FormatError(source + ": unreadable PNG header (" + stbi_failure_reason() + ")");
    }
    info.bits_per_channel = stbi_is_16_bit_from_memory(data, n) ? 16 : 8;
  }
  if (info.width <= 0 || info.height <= 0 || info.width > detail::kMaxImageSide ||
      info.height > detail::kMaxImageSide ||
      static_cast<long long>(info.width) * info.height > detail::kMaxImagePixels) {
    throw FormatError(source + ": image of " + std::to_string(info.width) + "x" + std::to_string(info.height) +
                      " pixels is outside 1.." + std::to_string(detail::kMaxImageSide) + " per side and " +
                      std::to_string(detail::kMaxImagePixels / 1000000) + " megapixels");
  }
  if (info.channels < 1 || info.channels > 4) {
    throw FormatError(source + ": " + std::to_string(info.channels) + " channels (1..4 expected)");
  }
  const long long bytes =
      static_cast<long long>(info.width) * info.height * info.channels * (info.bits_per_channel / 8);
  if (info.format == ImageFormat::kPng && bytes > detail::kMaxPngExpansion * static_cast<long long>(size)) {
    throw FormatError(source + ": a PNG of " + std::to_string(size) + " bytes cannot hold " +
                      std::to_string(info.width) + "x" + std::to_string(info.height) +
                      " pixels (truncated or forged header)");
  }
  if (info.format == ImageFormat::kPng) detail::check_png_structure(data, size, source);
  return info;
}

namespace detail {

inline void check_expected_size(const ImageInfo& info, ImageSize expected, const std::string& source) {
  if ((expected.width > 0 && info.width != expected.width) || (expected.height > 0 && info.height != expected.height)) {
    throw FormatError(source + ": image of " + std::to_string(info.width) + "x" + std::to_string(info.height) +
                      " pixels, expected " + std::to_string(expected.width) + "x" + std::to_string(expected.height));
  }
}

// stb's result must be the image the header announced; copied only then.
template <class T>
BasicImage<T> adopt_decoded(T* p, int w, int h, const ImageInfo& info, int channels, const std::string& source) {
  if (p == nullptr)
    throw FormatError(source + ": cannot decode " + to_string(info.format) + " (" + stbi_failure_reason() + ")");
  if (w != info.width || h != info.height) {
    stbi_image_free(p);
    throw FormatError(source + ": decoded " + std::to_string(w) + "x" + std::to_string(h) +
                      " pixels, the header said " + std::to_string(info.width) + "x" + std::to_string(info.height));
  }
  BasicImage<T> image(w, h, channels);
  std::copy(p, p + image.pixels.size(), image.pixels.begin());
  stbi_image_free(p);
  return image;
}

}  // namespace detail

// Decodes a PNG or JPEG from memory into `channels` (1 gray, 3 RGB, 4 RGBA) 8-bit channels (16-bit PNGs
// are reduced to 8 bits). `expected` (when positive) is the size the caller asked for: another size is a
// FormatError before anything is decoded.
inline Image decode_image(const std::uint8_t* data, size_t size, int channels = 3,
                          const std::string& source = "<memory>", ImageSize expected = {}) {
  if (channels < 1 || channels > 4) throw InvalidArgument("decode_image: channels must be 1..4");
  const ImageInfo info = probe_image(data, size, source);
  detail::check_expected_size(info, expected, source);
  if (info.format == ImageFormat::kJpeg) {
    detail::JpegHeader header;
    Image image;
    const std::string error = detail::jpeg_decode(data, size, channels, header, &image.pixels);
    if (!error.empty()) throw FormatError(source + ": cannot decode JPEG (" + error + ")");
    image.width = header.width;
    image.height = header.height;
    image.channels = channels;
    if (header.width != info.width || header.height != info.height ||
        image.pixels.size() !=
            static_cast<size_t>(header.width) * static_cast<size_t>(header.height) * static_cast<size_t>(channels)) {
      throw FormatError(source + ": the decoded JPEG is not the image its header announced");
    }
    return image;
  }
  int w = 0, h = 0, c = 0;
  std::uint8_t* p = stbi_load_from_memory(data, static_cast<int>(size), &w, &h, &c, channels);
  return detail::adopt_decoded(p, w, h, info, channels, source);
}

inline Image load_image(const std::string& path, int channels = 3, ImageSize expected = {}) {
  const auto bytes = detail::read_file_bytes(path);
  return decode_image(bytes.data(), bytes.size(), channels, path, expected);
}

// Decodes a 16-bit single-channel PNG (a depth image). An 8-bit, multi-channel or JPEG file is a
// FormatError: depth quantised to 8 bits is not depth.
inline Image16 decode_image16(const std::uint8_t* data, size_t size, const std::string& source = "<memory>",
                              ImageSize expected = {}) {
  const ImageInfo info = probe_image(data, size, source);
  if (info.format != ImageFormat::kPng) throw FormatError(source + ": a depth image must be a 16-bit PNG, found JPEG");
  if (info.bits_per_channel != 16 || info.channels != 1) {
    throw FormatError(source + ": a depth image must be a 16-bit single-channel PNG, found " +
                      std::to_string(info.bits_per_channel) + "-bit with " + std::to_string(info.channels) +
                      " channel" + (info.channels == 1 ? "" : "s"));
  }
  detail::check_expected_size(info, expected, source);
  int w = 0, h = 0, c = 0;
  std::uint16_t* p = stbi_load_16_from_memory(data, static_cast<int>(size), &w, &h, &c, 1);
  return detail::adopt_decoded(p, w, h, info, 1, source);
}

inline Image16 load_image16(const std::string& path, ImageSize expected = {}) {
  const auto bytes = detail::read_file_bytes(path);
  return decode_image16(bytes.data(), bytes.size(), path, expected);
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
