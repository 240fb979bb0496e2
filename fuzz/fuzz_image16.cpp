// libFuzzer target: 16-bit depth decoding (16-bit single-channel PNG only) either decodes or throws t2a::FormatError.
#include <track2act/io/image.hpp>

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const t2a::io::Image16 image = t2a::io::decode_image16(data, size, "fuzz");
    if (image.pixels.size() != static_cast<std::size_t>(image.width) * image.height) __builtin_trap();
  } catch (const t2a::FormatError&) {
  }
  return 0;
}
