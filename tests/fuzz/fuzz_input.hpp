// What the fuzz targets share: fuzzer bytes read as bounded integers (two
// bytes each, little-endian; short input reads as 0), and a check that
// traps, which libFuzzer reports with the input that caused it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace tw::fuzz {

struct Reader {
  const std::uint8_t* p;
  std::size_t n;
  std::int32_t next(std::int32_t lo, std::int32_t hi) {  // in [lo, hi]
    std::uint16_t v = 0;
    if (n >= 2) {
      std::memcpy(&v, p, 2);
      p += 2, n -= 2;
    } else if (n == 1) {
      v = *p++, n = 0;
    }
    return lo + static_cast<std::int32_t>(v % static_cast<std::uint32_t>(hi - lo + 1));
  }
};

inline void check(bool ok) {
  if (!ok) __builtin_trap();
}

}  // namespace tw::fuzz
