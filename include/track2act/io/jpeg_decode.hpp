// JPEG decoding with libjpeg-turbo (Debian's libjpeg62-turbo), for image.hpp. stb's JPEG decoder is not
// used: fuzzing found it indexing past its Huffman tables on a forged DHT segment, while libjpeg-turbo is
// the decoder every camera stack trusts. Any error or warning of the library (corrupt data, a premature
// end) is a FormatError: a robot acts on these pixels.
#pragma once

#include <track2act/core/error.hpp>

#include <csetjmp>
#include <cstddef>
#include <cstdint>
#include <cstdio>  // jpeglib.h needs FILE and size_t declared first
#include <string>
#include <vector>

#include <jpeglib.h>

namespace t2a::io::detail {

struct JpegHeader {
  int width = 0;
  int height = 0;
  int channels = 0;  // as stored: 1 gray, 3 colour (YCbCr or RGB), 4 CMYK / YCCK
};

// libjpeg reports errors through a callback that must not return: it jumps back to the setjmp of the
// call below with the library's message. Only plain data lives between setjmp and longjmp.
struct JpegErrors {
  jpeg_error_mgr manager;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

inline void jpeg_fail(j_common_ptr info) {
  auto* errors = reinterpret_cast<JpegErrors*>(info->err);
  (*info->err->format_message)(info, errors->message);
  std::longjmp(errors->jump, 1);
}

inline void jpeg_warn(j_common_ptr info, int level) {
  if (level < 0) jpeg_fail(info);  // a warning about corrupt data: refused like an error
}

// Reads the header only (`pixels` null), or the header and the image in `channels` 8-bit channels (1 gray,
// 3 RGB, 4 RGBA with opaque alpha). Returns an empty string, or libjpeg's message.
inline std::string jpeg_decode(const std::uint8_t* data, std::size_t size, int channels, JpegHeader& header,
                               std::vector<std::uint8_t>* pixels) {
  jpeg_decompress_struct info;
  JpegErrors errors;
  info.err = jpeg_std_error(&errors.manager);
  errors.manager.error_exit = jpeg_fail;
  errors.manager.emit_message = jpeg_warn;
  errors.message[0] = '\0';
  if (setjmp(errors.jump)) {
    jpeg_destroy_decompress(&info);
    return errors.message[0] ? std::string(errors.message) : std::string("libjpeg error");
  }
  jpeg_create_decompress(&info);
  jpeg_mem_src(&info, data, static_cast<unsigned long>(size));
  jpeg_read_header(&info, TRUE);
  header.width = static_cast<int>(info.image_width);
  header.height = static_cast<int>(info.image_height);
  header.channels = info.num_components;
  if (pixels == nullptr) {
    jpeg_destroy_decompress(&info);
    return "";
  }
  info.out_color_space = channels == 1 ? JCS_GRAYSCALE : channels == 3 ? JCS_RGB : JCS_EXT_RGBA;
  jpeg_start_decompress(&info);
  const std::size_t row =
      static_cast<std::size_t>(info.output_width) * static_cast<std::size_t>(info.output_components);
  pixels->resize(row * info.output_height);
  while (info.output_scanline < info.output_height) {
    JSAMPROW rows[1] = {pixels->data() + row * info.output_scanline};
    jpeg_read_scanlines(&info, rows, 1);
  }
  jpeg_finish_decompress(&info);
  jpeg_destroy_decompress(&info);
  return "";
}

}  // namespace t2a::io::detail
