// libFuzzer target: any byte string given to the safetensors reader either parses, and then every
// tensor converts without reading out of bounds, or throws t2a::FormatError. Anything else (a crash,
// another exception, a sanitizer report, an allocation beyond -malloc_limit_mb) is a finding.
#include <track2act/io/safetensors.hpp>

#include <cstddef>
#include <cstdint>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto file = t2a::io::SafeTensors::from_bytes(std::vector<std::uint8_t>(data, data + size), "fuzz");
    for (const auto& t : file.tensors()) {
      (void)file.to_double(t.name);
      if (t.dtype != t2a::io::Dtype::kF32 && t.dtype != t2a::io::Dtype::kF64 && t.dtype != t2a::io::Dtype::kF16 &&
          t.dtype != t2a::io::Dtype::kBF16) {
        (void)file.to_int64(t.name);
      }
    }
    (void)file.metadata_or("num_heads", "");
  } catch (const t2a::FormatError&) {
  }
  return 0;
}
