// libFuzzer target: tracks files (JSON) either load or throw t2a::FormatError.
#include <track2act/io/tracks_io.hpp>

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return 0;  // not JSON at all: the reader's caller reports that (load_tracks_json does)
  }
  try {
    const t2a::Tracks tracks = t2a::io::tracks_from_json(j, "fuzz");
    (void)t2a::io::tracks_to_json(tracks);
  } catch (const t2a::FormatError&) {
  }
  return 0;
}
