// The compiler's own baseline for the compositor benchmark: the same exactly
// rounded RGBA8 over as a plain scalar loop, built with -O3 -march=native
// (auto-vectorised), and a STREAM-like triad over the same bytes.
#include <cstddef>
#include <cstdint>

namespace tw::bench {

// Per pixel, channels unrolled, in 16-bit arithmetic (every intermediate
// fits): GCC 12 turns this into 16-bit vector lanes. The first version
// indexed alpha as s[(i & ~3) + 3] in a flat channel loop and was not
// vectorised at all (0.15 Gpx/s).
void over_rgba8_autovec(std::uint8_t* __restrict d, const std::uint8_t* __restrict s,
                        std::size_t n) {
  for (std::size_t p = 0; p < n; ++p) {
    const auto inv = static_cast<std::uint16_t>(255 - s[4 * p + 3]);
    for (int c = 0; c < 4; ++c) {
      const auto t = static_cast<std::uint16_t>(d[4 * p + c] * inv + 128);
      const auto v = static_cast<std::uint16_t>(s[4 * p + c] + ((t + (t >> 8)) >> 8));
      d[4 * p + c] = static_cast<std::uint8_t>(v > 255 ? 255 : v);
    }
  }
}

// a = b + k * c: two streams read, one written, like compositing's
// src + dst -> dst (12 bytes per RGBA8 pixel).
void triad(float* __restrict a, const float* __restrict b, const float* __restrict c, float k,
           std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    a[i] = b[i] + k * c[i];
}

// a += k * b: the in-place form. The three-array triad counts 12 bytes a
// pixel but moves 16 (the written array is read first: write-allocate); this
// one moves what it counts, as an in-place compositing kernel does.
void triad_inplace(float* __restrict a, const float* __restrict b, float k, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    a[i] += k * b[i];
}

}  // namespace tw::bench
