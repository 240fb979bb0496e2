// libFuzzer target: 8-bit image decoding (PNG and JPEG only) either decodes or throws t2a::FormatError.
#include <track2act/io/image.hpp>

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  for (int channels : {3, 1}) {
    try {
      const t2a::io::Image image = t2a::io::decode_image(data, size, channels, "fuzz");
      if (image.pixels.size() != static_cast<std::size_t>(image.width) * image.height * channels) __builtin_trap();
    } catch (const t2a::FormatError&) {
    }
  }
  return 0;
}
