// FNV-1a, 64 bit: the state hash (determinism and replay), the model-file checksum and the
// content hash of prepared-organ caches. Not cryptographic; stable across platforms of one
// endianness.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace lapsph {

struct Fnv1a {
  std::uint64_t value = 14695981039346656037ull;
  void mix(const void* data, std::size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < bytes; ++i) value = (value ^ p[i]) * 1099511628211ull;
  }
  void mix(std::string_view s) { mix(s.data(), s.size()); }
};

}  // namespace lapsph
