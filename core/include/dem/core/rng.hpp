// Counter-based random numbers keyed on (seed, stream, counter): results never depend on thread order.
#pragma once
#include <cstdint>

namespace dem::core {

/// splitmix64 finaliser (Steele, Lea & Flood 2014), a bijective 64-bit mix.
inline std::uint64_t mix64(std::uint64_t z) noexcept {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

/// Uniform double in [0, 1) for (seed, stream, counter).
inline double uniform01(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter) noexcept {
  const std::uint64_t h = mix64(mix64(mix64(seed) ^ stream) ^ counter);
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

}  // namespace dem::core
