// libFuzzer target: query-point files (JSON [x, y] pairs) either load or throw t2a::FormatError.
#include <track2act/io/points_io.hpp>

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return 0;
  }
  try {
    const t2a::Points2f points = t2a::io::points_from_json(j, {256, 192}, "fuzz");
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      if (!(points(i, 0) >= 0.0f && points(i, 0) <= 256.0f && points(i, 1) >= 0.0f && points(i, 1) <= 192.0f)) {
        __builtin_trap();  // a point outside the image got through
      }
    }
  } catch (const t2a::FormatError&) {
  }
  return 0;
}
