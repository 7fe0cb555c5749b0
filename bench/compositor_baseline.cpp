// The compiler's own baseline for the compositor benchmark: the same exactly
// rounded RGBA8 over as a plain scalar loop, built with -O3 -march=native
// (auto-vectorised), and a STREAM-like triad over the same bytes.
#include <cstddef>
#include <cstdint>

namespace tw::bench {

void over_rgba8_autovec(std::uint8_t* __restrict d, const std::uint8_t* __restrict s,
                        std::size_t n) {
  for (std::size_t i = 0; i < 4 * n; ++i) {
    const std::uint32_t inv = 255U - s[(i & ~std::size_t{3}) + 3];
    const std::uint32_t t = d[i] * inv + 128;
    const std::uint32_t v = s[i] + ((t + (t >> 8)) >> 8);
    d[i] = static_cast<std::uint8_t>(v > 255 ? 255 : v);
  }
}

// a = b + k * c: two streams read, one written, like compositing's
// src + dst -> dst (12 bytes per RGBA8 pixel).
void triad(float* __restrict a, const float* __restrict b, const float* __restrict c, float k,
           std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    a[i] = b[i] + k * c[i];
}

}  // namespace tw::bench
