// convert_pixels: per channel, exactly rounded.
#include "tilewire/compositor/convert.hpp"

#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "narrow_avx2.hpp"

namespace tw::compositor {
namespace {

// The widening and narrowing a mixed-precision pipeline does on every pixel
// of every stage run as AVX2 loops where the CPU has it.

// v * 257 = v | v << 8: exact. AVX2 takes 16 values a step (the compiler's
// own vectorisation of the plain loop ran at a quarter of that).
__attribute__((target("avx2"))) void widen8to16_avx2(const std::uint8_t* s, std::uint16_t* d,
                                                     std::size_t values) noexcept {
  std::size_t i = 0;
  for (; i + 16 <= values; i += 16) {
    const __m256i w =
        _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(s + i)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + i),
                        _mm256_or_si256(w, _mm256_slli_epi16(w, 8)));
  }
  for (; i < values; ++i)
    d[i] = static_cast<std::uint16_t>(s[i] * 257U);
}

bool has_avx2() noexcept;

void widen8to16(const std::uint8_t* s, std::uint16_t* d, std::size_t values) noexcept {
  if (has_avx2()) return widen8to16_avx2(s, d, values);
  for (std::size_t i = 0; i < values; ++i)
    d[i] = static_cast<std::uint16_t>(s[i] * 257U);
}

// round(v * 255 / 65535) for every v: t = v * 255 + 32767 < 2^24, and
// t / 65535 = (t + (t >> 16) + 1) >> 16 there (as mul_un16's identity).
void narrow16to8_scalar(const std::uint16_t* s, std::uint8_t* d, std::size_t values) noexcept {
  for (std::size_t i = 0; i < values; ++i) {
    const std::uint32_t t = s[i] * 255U + 32767U;
    d[i] = static_cast<std::uint8_t>((t + (t >> 16) + 1U) >> 16);
  }
}

// 32 values a step, the same results (narrow_avx2.hpp).
__attribute__((target("avx2"))) void narrow16to8_avx2(const std::uint16_t* s, std::uint8_t* d,
                                                      std::size_t values) noexcept {
  std::size_t i = 0;
  for (; i + 32 <= values; i += 32) {
    const __m256i lo = narrow16_256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + i)));
    const __m256i hi =
        narrow16_256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + i + 16)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + i), pack_narrowed(lo, hi));
  }
  narrow16to8_scalar(s + i, d + i, values - i);
}

bool has_avx2() noexcept {
  static const bool avx2 = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") != 0;
  }();
  return avx2;
}

void narrow16to8(const std::uint16_t* s, std::uint8_t* d, std::size_t values) noexcept {
  if (has_avx2()) return narrow16to8_avx2(s, d, values);
  narrow16to8_scalar(s, d, values);
}

// v / 255 rounded to float, 8 values a step: the float division is
// correctly rounded, and for every v in 0..255 it gives the bits of the
// double quotient rounded to float (the generic path; checked by the tests).
__attribute__((target("avx2"))) void widen8to32f_avx2(const std::uint8_t* s, float* d,
                                                      std::size_t values) noexcept {
  const __m256 k = _mm256_set1_ps(255.0F);
  std::size_t i = 0;
  for (; i + 8 <= values; i += 8) {
    std::uint64_t eight;
    std::memcpy(&eight, s + i, sizeof(eight));
    const __m256i w = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(static_cast<long long>(eight)));
    _mm256_storeu_ps(d + i, _mm256_div_ps(_mm256_cvtepi32_ps(w), k));
  }
  for (; i < values; ++i)
    d[i] = static_cast<float>(s[i] / 255.0);
}

// round(clamp(v, 0, 1) * 255), halves away from zero, NaN to 0: in double,
// where v * 255 is exact, as floor(x + 0.5) for x >= 0; 4 values a step.
__attribute__((target("avx2"))) void narrow32fto8_avx2(const float* s, std::uint8_t* d,
                                                       std::size_t values) noexcept {
  const __m256d k = _mm256_set1_pd(255.0), half = _mm256_set1_pd(0.5);
  const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0F);
  std::size_t i = 0;
  for (; i + 4 <= values; i += 4) {
    // max(v, 0) is 0 for NaN (the second operand wins an unordered compare).
    const __m128 v = _mm_min_ps(_mm_max_ps(_mm_loadu_ps(s + i), zero), one);
    const __m256d x = _mm256_floor_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_cvtps_pd(v), k), half));
    const __m128i q = _mm256_cvttpd_epi32(x);
    const __m128i b = _mm_packus_epi16(_mm_packus_epi32(q, q), q);
    const int four = _mm_cvtsi128_si32(b);
    std::memcpy(d + i, &four, sizeof(four));
  }
  for (; i < values; ++i) {
    const float v = s[i];
    d[i] = static_cast<std::uint8_t>(v > 0 ? std::floor(std::min(v, 1.0F) * 255.0 + 0.5) : 0);
  }
}

double max_of(PixelFormat f) {
  return f == PixelFormat::rgba8 ? 255.0 : f == PixelFormat::rgba16 ? 65535.0 : 1.0;
}

}  // namespace

void convert_pixels(PixelFormat from, PixelFormat to, const void* src, void* dst,
                    std::size_t n) noexcept {
  const std::size_t values = 4 * n;
  if (from == to) {
    std::memcpy(dst, src, values * (bytes_per_pixel(from) / 4));
    return;
  }
  if (from == PixelFormat::rgba8 && to == PixelFormat::rgba16) {  // exact: v * 257
    widen8to16(static_cast<const std::uint8_t*>(src), static_cast<std::uint16_t*>(dst), values);
    return;
  }
  if (from == PixelFormat::rgba16 && to == PixelFormat::rgba8) {
    narrow16to8(static_cast<const std::uint16_t*>(src), static_cast<std::uint8_t*>(dst), values);
    return;
  }
  if (from == PixelFormat::rgba8 && to == PixelFormat::rgba32f && has_avx2()) {
    widen8to32f_avx2(static_cast<const std::uint8_t*>(src), static_cast<float*>(dst), values);
    return;
  }
  if (from == PixelFormat::rgba32f && to == PixelFormat::rgba8 && has_avx2()) {
    narrow32fto8_avx2(static_cast<const float*>(src), static_cast<std::uint8_t*>(dst), values);
    return;
  }
  // Through double: every integer value and float is exact there.
  const double from_max = max_of(from), to_max = max_of(to);
  for (std::size_t i = 0; i < values; ++i) {
    double v;
    switch (from) {
      case PixelFormat::rgba8:
        v = static_cast<const std::uint8_t*>(src)[i] / from_max;
        break;
      case PixelFormat::rgba16:
        v = static_cast<const std::uint16_t*>(src)[i] / from_max;
        break;
      default:
        v = static_cast<const float*>(src)[i];
        v = std::isnan(v) ? 0.0 : std::clamp(v, 0.0, 1.0);  // NaN: no colour
        break;
    }
    switch (to) {
      case PixelFormat::rgba8:
        static_cast<std::uint8_t*>(dst)[i] = static_cast<std::uint8_t>(std::lround(v * to_max));
        break;
      case PixelFormat::rgba16:
        static_cast<std::uint16_t*>(dst)[i] = static_cast<std::uint16_t>(std::lround(v * to_max));
        break;
      default:
        static_cast<float*>(dst)[i] = static_cast<float>(v);
        break;
    }
  }
}

}  // namespace tw::compositor
