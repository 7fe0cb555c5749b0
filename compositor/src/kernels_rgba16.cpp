// RGBA16 over/under with AVX2 (4 pixels per step), bit-exact with the scalar
// loop: products in 32-bit lanes, mul_un16 = (t + (t >> 16)) >> 16 with
// t = x * y + 32768, which 32 bits hold (see kernels.hpp).
#include <immintrin.h>

#include <cstring>

#include "tilewire/compositor/kernels.hpp"

namespace tw::compositor {

// The portable loops (kernels_wide.cpp).
void over_rgba16_generic(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept;
void under_rgba16_generic(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept;

namespace {

#define TW_AVX2 __attribute__((target("avx2")))

// Alpha (channel 3 of each 8-byte pixel) to all four channels.
TW_AVX2 inline __m256i alpha16(__m256i v) {
  const __m256i idx = _mm256_setr_epi8(6, 7, 6, 7, 6, 7, 6, 7, 14, 15, 14, 15, 14, 15, 14, 15, 6, 7, 6,
                                       7, 6, 7, 6, 7, 14, 15, 14, 15, 14, 15, 14, 15);
  return _mm256_shuffle_epi8(v, idx);
}

// mul_un16 on 8 channels widened to 32 bits.
TW_AVX2 inline __m256i mul_un16_half(__m128i a, __m128i b) {
  __m256i t = _mm256_mullo_epi32(_mm256_cvtepu16_epi32(a), _mm256_cvtepu16_epi32(b));
  t = _mm256_add_epi32(t, _mm256_set1_epi32(32768));
  return _mm256_srli_epi32(_mm256_add_epi32(t, _mm256_srli_epi32(t, 16)), 16);
}

// x * y / 65535 exactly rounded on 16 channels.
TW_AVX2 inline __m256i mul_un16_256(__m256i x, __m256i y) {
  const __m256i lo = mul_un16_half(_mm256_castsi256_si128(x), _mm256_castsi256_si128(y));
  const __m256i hi = mul_un16_half(_mm256_extracti128_si256(x, 1), _mm256_extracti128_si256(y, 1));
  // packus works per 128-bit lane: restore the channel order afterwards.
  return _mm256_permute4x64_epi64(_mm256_packus_epi32(lo, hi), 0xD8);
}

TW_AVX2 void over_avx2(std::uint16_t* d, const std::uint16_t* s, std::size_t n) {
  const __m256i ones = _mm256_set1_epi16(-1);
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    const __m256i inv = _mm256_xor_si256(alpha16(vs), ones);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i), _mm256_adds_epu16(vs, mul_un16_256(vd, inv)));
  }
  over_rgba16_generic(d + 4 * i, s + 4 * i, n - i);
}

TW_AVX2 void under_avx2(std::uint16_t* d, const std::uint16_t* s, std::size_t n) {
  const __m256i ones = _mm256_set1_epi16(-1);
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    const __m256i ad = alpha16(vd);
    if (_mm256_movemask_epi8(_mm256_cmpeq_epi16(ad, ones)) == -1) continue;  // opaque: early termination
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i inv = _mm256_xor_si256(ad, ones);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i), _mm256_adds_epu16(vd, mul_un16_256(vs, inv)));
  }
  under_rgba16_generic(d + 4 * i, s + 4 * i, n - i);
}

bool has_avx2() {
  static const bool yes = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") != 0 && best_kernel_level() != KernelLevel::scalar;
  }();
  return yes;
}

}  // namespace

void over_rgba16(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept {
  if (has_avx2()) return over_avx2(d, s, n);
  over_rgba16_generic(d, s, n);
}

void under_rgba16(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept {
  if (has_avx2()) return under_avx2(d, s, n);
  under_rgba16_generic(d, s, n);
}

}  // namespace tw::compositor
