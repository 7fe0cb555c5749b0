// The portable kernels (kernels_generic.hpp): RGBA16, RGBA32F and depth as
// plain loops the compiler vectorises,
// cloned per target (AVX-512, AVX2, baseline) and picked at load time.
// Built with -ffp-contract=off (GCC would fuse multiply-adds in the vector
// body but not always in the tail), so every clone and every tail computes
// the same bits.
#include <cmath>

#include "flush_denormals.hpp"
#include "kernels_generic.hpp"
#include "tilewire/compositor/detail/kernels.hpp"

namespace tw::compositor {

// Under ThreadSanitizer the clones' ifunc resolvers would run instrumented
// before the runtime is up (a crash at load): one plain version there.
#if defined(__SANITIZE_THREAD__)
#define TW_CLONES
#else
#define TW_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#endif

// RGBA16 and RGBA32F over/under and all depth loops here are the *_generic
// fallbacks of the AVX2 kernels (kernels_generic.hpp); the compiler's own
// vectorisation of them ran at ~0.2-0.4 Gpx/s.

TW_CLONES void over_rgba16_generic(std::uint16_t* d, const std::uint16_t* s,
                                   std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t inv = 65535U - s[4 * i + 3];
    for (int c = 0; c < 4; ++c) {
      const std::uint32_t v = s[4 * i + c] + mul_un16(d[4 * i + c], inv);
      d[4 * i + c] = static_cast<std::uint16_t>(v > 65535U ? 65535U : v);
    }
  }
}

TW_CLONES void under_rgba16_generic(std::uint16_t* d, const std::uint16_t* s,
                                    std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t inv = 65535U - d[4 * i + 3];
    for (int c = 0; c < 4; ++c) {
      const std::uint32_t v = d[4 * i + c] + mul_un16(s[4 * i + c], inv);
      d[4 * i + c] = static_cast<std::uint16_t>(v > 65535U ? 65535U : v);
    }
  }
}

// Float sums saturate at 1.0, the nominal maximum, like the integer formats
// at theirs: valid premultiplied input never exceeds it, and invalid input
// (colour above alpha) then composites to the same image in every format.
inline float sat1(float v) {
  return v > 1.0F ? 1.0F : v;
}

TW_CLONES void over_rgba32f_generic(float* d, const float* s, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const float inv = 1.0F - s[4 * i + 3];
    for (int c = 0; c < 4; ++c)
      d[4 * i + c] = sat1(s[4 * i + c] + d[4 * i + c] * inv);
  }
}

TW_CLONES void under_rgba32f_generic(float* d, const float* s, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const float inv = 1.0F - d[4 * i + 3];
    for (int c = 0; c < 4; ++c)
      d[4 * i + c] = sat1(d[4 * i + c] + s[4 * i + c] * inv);
  }
}

// max and add for the wide formats; add saturates at the format's maximum
// (1.0 for float32), as the float64 reference does.
TW_CLONES void max_rgba16(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept {
  for (std::size_t i = 0; i < 4 * n; ++i)
    d[i] = s[i] > d[i] ? s[i] : d[i];
}

TW_CLONES void add_rgba16(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept {
  for (std::size_t i = 0; i < 4 * n; ++i) {
    const std::uint32_t v = std::uint32_t{d[i]} + s[i];
    d[i] = static_cast<std::uint16_t>(v > 65535U ? 65535U : v);
  }
}

// NaN inputs: `s > d` is false, so a NaN source never replaces a value.
TW_CLONES void max_rgba32f(float* d, const float* s, std::size_t n) noexcept {
  for (std::size_t i = 0; i < 4 * n; ++i)
    d[i] = s[i] > d[i] ? s[i] : d[i];
}

TW_CLONES void add_rgba32f(float* d, const float* s, std::size_t n) noexcept {
  const detail::FlushDenormals ftz;
  for (std::size_t i = 0; i < 4 * n; ++i)
    d[i] = sat1(d[i] + s[i]);
}

// `src < dst` is false for NaN on either side, and NaN dst must lose to any
// surface: hence the explicit isnan test on dst.
// Written as selects, not a branch: with surfaces interleaved a branch
// mispredicts on every other pixel (0.19 Gpx/s measured), selects vectorise.
template <typename T>
[[gnu::always_inline]] inline void depth_select(T* d, float* dz, const T* s, const float* sz,
                                                std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    const bool take = sz[i] < dz[i] || (std::isnan(dz[i]) && !std::isnan(sz[i]));
    dz[i] = take ? sz[i] : dz[i];
    for (int c = 0; c < 4; ++c)
      d[4 * i + c] = take ? s[4 * i + c] : d[4 * i + c];
  }
}

// Out of place, `d` null meaning background (colour 0, depth +inf).
TW_CLONES void depth_rgba8_to_generic(std::uint8_t* o, float* oz, const std::uint8_t* d,
                                      const float* dz, const std::uint8_t* s, const float* sz,
                                      std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const float z = d != nullptr ? dz[i] : INFINITY;
    const bool take = sz[i] < z || (std::isnan(z) && !std::isnan(sz[i]));
    oz[i] = take ? sz[i] : z;
    for (int c = 0; c < 4; ++c)
      o[4 * i + c] = take ? s[4 * i + c] : d != nullptr ? d[4 * i + c] : std::uint8_t{0};
  }
}

TW_CLONES void depth_rgba8_generic(std::uint8_t* d, float* dz, const std::uint8_t* s,
                                   const float* sz, std::size_t n) noexcept {
  depth_select(d, dz, s, sz, n);
}

TW_CLONES void depth_rgba16_generic(std::uint16_t* d, float* dz, const std::uint16_t* s,
                                    const float* sz, std::size_t n) noexcept {
  depth_select(d, dz, s, sz, n);
}

TW_CLONES void depth_rgba32f_generic(float* d, float* dz, const float* s, const float* sz,
                                     std::size_t n) noexcept {
  depth_select(d, dz, s, sz, n);
}

}  // namespace tw::compositor
