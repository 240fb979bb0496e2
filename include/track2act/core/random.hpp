// SplitMix64 (Steele, Lea, Flood 2014), the one pseudo-random generator of the library: one 64-bit word of state,
// passes BigCrush, identical on every platform. RANSAC draws its samples from it; the samplers' seeded noise
// hashes (seed, sample, step, index) with its mixing function.
#pragma once

#include <cstdint>

namespace t2a {

// The SplitMix64 output function of a state z (the golden-ratio increment included): a strong 64-bit hash.
inline std::uint64_t splitmix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    const std::uint64_t z = splitmix64(state_);
    state_ += 0x9E3779B97F4A7C15ull;
    return z;
  }
  // Uniform in [0, n) by the multiply-shift map of the top 32 bits (bias below 2^-32 * n, n < 2^32).
  std::uint32_t below(std::uint32_t n) {
    return static_cast<std::uint32_t>(((next() >> 32) * static_cast<std::uint64_t>(n)) >> 32);
  }

 private:
  std::uint64_t state_;
};

}  // namespace t2a
