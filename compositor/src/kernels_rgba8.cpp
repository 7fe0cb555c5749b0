// RGBA8 kernels: the scalar reference and AVX2 / AVX-512BW versions of the
// same arithmetic. The SIMD forms compute mul_un8 as mulhi(x*y + 128, 257),
// which equals ((t >> 8) + t) >> 8 for every t a product of two bytes can
// reach, so they are bit-exact with the scalar loop (tested exhaustively).
#include <immintrin.h>

#include <algorithm>
#include <cstring>

#include "tilewire/compositor/kernels.hpp"

namespace tw::compositor {
namespace {

inline std::uint8_t sat8(std::uint32_t v) {
  return static_cast<std::uint8_t>(v > 255 ? 255 : v);
}

void over_scalar(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i, d += 4, s += 4) {
    const std::uint32_t inv = 255U - s[3];
    for (int c = 0; c < 4; ++c)
      d[c] = sat8(s[c] + mul_un8(d[c], inv));
  }
}
void under_scalar(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i, d += 4, s += 4) {
    const std::uint32_t inv = 255U - d[3];
    if (inv == 0) continue;  // already opaque: front-to-back stops touching it
    for (int c = 0; c < 4; ++c)
      d[c] = sat8(d[c] + mul_un8(s[c], inv));
  }
}
void max_scalar(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < 4 * n; ++i)
    d[i] = std::max(d[i], s[i]);
}
void add_scalar(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < 4 * n; ++i)
    d[i] = sat8(std::uint32_t{d[i]} + s[i]);
}

// ---- AVX2: 8 pixels per step ----------------------------------------------

__attribute__((target("avx2"))) inline __m256i alpha_bcast256(__m256i v) {
  const __m256i idx = _mm256_setr_epi8(3, 3, 3, 3, 7, 7, 7, 7, 11, 11, 11, 11, 15, 15, 15, 15, 3, 3,
                                       3, 3, 7, 7, 7, 7, 11, 11, 11, 11, 15, 15, 15, 15);
  return _mm256_shuffle_epi8(v, idx);
}
// x * y / 255 exactly rounded, per byte.
__attribute__((target("avx2"))) inline __m256i mul_un8_256(__m256i x, __m256i y) {
  const __m256i zero = _mm256_setzero_si256();
  const __m256i c128 = _mm256_set1_epi16(128);
  const __m256i c257 = _mm256_set1_epi16(257);
  __m256i lo = _mm256_mullo_epi16(_mm256_unpacklo_epi8(x, zero), _mm256_unpacklo_epi8(y, zero));
  __m256i hi = _mm256_mullo_epi16(_mm256_unpackhi_epi8(x, zero), _mm256_unpackhi_epi8(y, zero));
  lo = _mm256_mulhi_epu16(_mm256_add_epi16(lo, c128), c257);
  hi = _mm256_mulhi_epu16(_mm256_add_epi16(hi, c128), c257);
  return _mm256_packus_epi16(lo, hi);
}

__attribute__((target("avx2"))) void over_avx2(std::uint8_t* d, const std::uint8_t* s,
                                               std::size_t n) {
  const __m256i ones = _mm256_set1_epi8(static_cast<char>(0xff));
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    const __m256i inv = _mm256_xor_si256(alpha_bcast256(vs), ones);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i),
                        _mm256_adds_epu8(vs, mul_un8_256(vd, inv)));
  }
  over_scalar(d + 4 * i, s + 4 * i, n - i);
}
__attribute__((target("avx2"))) void under_avx2(std::uint8_t* d, const std::uint8_t* s,
                                                std::size_t n) {
  const __m256i ones = _mm256_set1_epi8(static_cast<char>(0xff));
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    const __m256i ad = alpha_bcast256(vd);
    // Eight opaque pixels: nothing behind them can show (early termination).
    if (_mm256_movemask_epi8(_mm256_cmpeq_epi8(ad, ones)) == -1) continue;
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i inv = _mm256_xor_si256(ad, ones);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i),
                        _mm256_adds_epu8(vd, mul_un8_256(vs, inv)));
  }
  under_scalar(d + 4 * i, s + 4 * i, n - i);
}
__attribute__((target("avx2"))) void max_avx2(std::uint8_t* d, const std::uint8_t* s,
                                              std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i), _mm256_max_epu8(vd, vs));
  }
  max_scalar(d + 4 * i, s + 4 * i, n - i);
}
__attribute__((target("avx2"))) void add_avx2(std::uint8_t* d, const std::uint8_t* s,
                                              std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i), _mm256_adds_epu8(vd, vs));
  }
  add_scalar(d + 4 * i, s + 4 * i, n - i);
}

// ---- AVX-512BW: 16 pixels per step, masked tail --------------------------

#define TW_AVX512 __attribute__((target("avx512f,avx512bw")))

TW_AVX512 inline __m512i alpha_bcast512(__m512i v) {
  const __m512i idx = _mm512_set4_epi32(0x0f0f0f0f, 0x0b0b0b0b, 0x07070707, 0x03030303);
  return _mm512_shuffle_epi8(v, idx);
}
TW_AVX512 inline __m512i mul_un8_512(__m512i x, __m512i y) {
  const __m512i zero = _mm512_setzero_si512();
  const __m512i c128 = _mm512_set1_epi16(128);
  const __m512i c257 = _mm512_set1_epi16(257);
  __m512i lo = _mm512_mullo_epi16(_mm512_unpacklo_epi8(x, zero), _mm512_unpacklo_epi8(y, zero));
  __m512i hi = _mm512_mullo_epi16(_mm512_unpackhi_epi8(x, zero), _mm512_unpackhi_epi8(y, zero));
  lo = _mm512_mulhi_epu16(_mm512_add_epi16(lo, c128), c257);
  hi = _mm512_mulhi_epu16(_mm512_add_epi16(hi, c128), c257);
  return _mm512_packus_epi16(lo, hi);
}
// Mask of the bytes of the first `pixels` (<= 16) pixels.
TW_AVX512 inline __mmask64 tail_mask(std::size_t pixels) {
  return pixels >= 16 ? ~__mmask64{0} : ((__mmask64{1} << (4 * pixels)) - 1);
}

TW_AVX512 void over_avx512(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  const __m512i ones = _mm512_set1_epi8(static_cast<char>(0xff));
  for (std::size_t i = 0; i < n; i += 16) {
    const __mmask64 m = tail_mask(n - i);
    const __m512i vs = _mm512_maskz_loadu_epi8(m, s + 4 * i);
    const __m512i vd = _mm512_maskz_loadu_epi8(m, d + 4 * i);
    const __m512i inv = _mm512_xor_si512(alpha_bcast512(vs), ones);
    _mm512_mask_storeu_epi8(d + 4 * i, m, _mm512_adds_epu8(vs, mul_un8_512(vd, inv)));
  }
}
TW_AVX512 void under_avx512(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  const __m512i ones = _mm512_set1_epi8(static_cast<char>(0xff));
  for (std::size_t i = 0; i < n; i += 16) {
    const __mmask64 m = tail_mask(n - i);
    const __m512i vd = _mm512_maskz_loadu_epi8(m, d + 4 * i);
    const __m512i ad = alpha_bcast512(vd);
    if ((_mm512_cmpeq_epi8_mask(ad, ones) & m) == m) continue;  // all opaque: early termination
    const __m512i vs = _mm512_maskz_loadu_epi8(m, s + 4 * i);
    const __m512i inv = _mm512_xor_si512(ad, ones);
    _mm512_mask_storeu_epi8(d + 4 * i, m, _mm512_adds_epu8(vd, mul_un8_512(vs, inv)));
  }
}
TW_AVX512 void max_avx512(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < n; i += 16) {
    const __mmask64 m = tail_mask(n - i);
    const __m512i vs = _mm512_maskz_loadu_epi8(m, s + 4 * i);
    const __m512i vd = _mm512_maskz_loadu_epi8(m, d + 4 * i);
    _mm512_mask_storeu_epi8(d + 4 * i, m, _mm512_max_epu8(vd, vs));
  }
}
TW_AVX512 void add_avx512(std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < n; i += 16) {
    const __mmask64 m = tail_mask(n - i);
    const __m512i vs = _mm512_maskz_loadu_epi8(m, s + 4 * i);
    const __m512i vd = _mm512_maskz_loadu_epi8(m, d + 4 * i);
    _mm512_mask_storeu_epi8(d + 4 * i, m, _mm512_adds_epu8(vd, vs));
  }
}

KernelLevel resolve(KernelLevel l) noexcept {
  return l == KernelLevel::best ? best_kernel_level() : l;
}

}  // namespace

KernelLevel best_kernel_level() noexcept {
  static const KernelLevel level = [] {
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512f"))
      return KernelLevel::avx512bw;
    if (__builtin_cpu_supports("avx2")) return KernelLevel::avx2;
    return KernelLevel::scalar;
  }();
  return level;
}

std::string_view kernel_level_name(KernelLevel l) noexcept {
  switch (l) {
    case KernelLevel::scalar:
      return "scalar";
    case KernelLevel::avx2:
      return "avx2";
    case KernelLevel::avx512bw:
      return "avx512bw";
    case KernelLevel::best:
      return kernel_level_name(best_kernel_level());
  }
  return "?";
}

#define TW_DISPATCH(name)                                                      \
  void name##_rgba8(std::uint8_t* dst, const std::uint8_t* src, std::size_t n, \
                    KernelLevel l) noexcept {                                  \
    switch (resolve(l)) {                                                      \
      case KernelLevel::avx512bw:                                              \
        return name##_avx512(dst, src, n);                                     \
      case KernelLevel::avx2:                                                  \
        return name##_avx2(dst, src, n);                                       \
      default:                                                                 \
        return name##_scalar(dst, src, n);                                     \
    }                                                                          \
  }
TW_DISPATCH(over)
TW_DISPATCH(under)
TW_DISPATCH(max)
TW_DISPATCH(add)
#undef TW_DISPATCH

}  // namespace tw::compositor
