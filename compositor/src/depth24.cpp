// 24-bit depth packing and the depth test on packed rows (depth24.hpp):
// a scalar loop, and AVX2 eight pixels a step with the same results.
#include "tilewire/compositor/depth24.hpp"

#include <immintrin.h>

#include <cmath>
#include <cstring>

#include "tilewire/compositor/kernels.hpp"

namespace tw::compositor {

namespace {

constexpr std::uint32_t kBackgroundZr = kDepth24None << 8;
constexpr float kScaleF = 16777215.0F;

// AVX2 with FMA (every AVX2 CPU but a few early VIA ones has both).
bool vector_kernels(KernelLevel l) noexcept {
  static const bool fma = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("fma") != 0;
  }();
  return fma && (l == KernelLevel::best ? best_kernel_level() : l) != KernelLevel::scalar;
}

// A packet's planes follow each other in a tile buffer at 6 bytes a pixel,
// so a zr row need not be 4-byte aligned: the scalar code goes through
// memcpy (the vector code loads unaligned anyway).
std::uint32_t get32(const std::uint32_t* p, std::size_t i) noexcept {
  std::uint32_t v;
  std::memcpy(&v, p + i, sizeof(v));
  return v;
}
void put32(std::uint32_t* p, std::size_t i, std::uint32_t v) noexcept {
  std::memcpy(p + i, &v, sizeof(v));
}

// One pixel packed: its zr and gb words; returns whether it was exact.
bool pack_one(const std::uint8_t* c, float d, std::uint32_t& zr, std::uint16_t& gb) noexcept {
  const std::uint32_t code = depth24_code(d);
  if (code == kDepth24None) {
    zr = kBackgroundZr;
    gb = 0;
  } else {
    zr = code << 8 | c[0];
    gb = static_cast<std::uint16_t>(c[1] | c[2] << 8);
  }
  return depth24_exact(c, d);
}

std::size_t pack_to_scalar(std::uint32_t* ozr, std::uint16_t* ogb, const std::uint32_t* uzr,
                           const std::uint16_t* ugb, const std::uint8_t* s, const float* sz,
                           std::size_t n) noexcept {
  std::size_t inexact = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t zr;
    std::uint16_t gb;
    inexact += pack_one(s + 4 * i, sz[i], zr, gb) ? 0 : 1;
    const std::uint32_t up = uzr != nullptr ? get32(uzr, i) : kBackgroundZr;
    const bool take = (zr >> 8) < (up >> 8);  // a tie keeps upstream
    put32(ozr, i, take ? zr : up);
    ogb[i] = take ? gb : (ugb != nullptr ? ugb[i] : std::uint16_t{0});
  }
  return inexact;
}

void unpack_scalar(std::uint8_t* o, float* oz, const std::uint32_t* zr, const std::uint16_t* gb,
                   std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t w = get32(zr, i), code = w >> 8;
    const bool surface = code != kDepth24None;
    o[4 * i + 0] = surface ? static_cast<std::uint8_t>(w) : 0;
    o[4 * i + 1] = surface ? static_cast<std::uint8_t>(gb[i]) : 0;
    o[4 * i + 2] = surface ? static_cast<std::uint8_t>(gb[i] >> 8) : 0;
    o[4 * i + 3] = surface ? 255 : 0;
    oz[i] = depth24_depth(code);
  }
}

#define TW_AVX2 __attribute__((target("avx2")))
// One attribute with both: clang keeps only the last of two target attributes.
#define TW_AVX2_FMA __attribute__((target("avx2,fma")))

// The code of eight depths: round(d * (2^24 - 1)) with the product rounded
// to float (which every 24-bit value survives: tests/test_depth24.cpp), 0
// at or below 0, kDepth24None from 1 up and for NaN. `surface` gets the
// lanes below 1, `product` the rounded products.
TW_AVX2 inline __m256i codes8(__m256 d, __m256& surface, __m256& product) {
  product = _mm256_mul_ps(d, _mm256_set1_ps(kScaleF));
  surface = _mm256_cmp_ps(d, _mm256_set1_ps(1.0F), _CMP_LT_OQ);
  // Negative products (and NaN's 0x80000000) become 0; NaN is not a surface.
  const __m256i q = _mm256_max_epi32(_mm256_cvtps_epi32(product), _mm256_setzero_si256());
  return _mm256_blendv_epi8(_mm256_set1_epi32(static_cast<int>(kDepth24None)), q,
                            _mm256_castps_si256(surface));
}

TW_AVX2 inline __m256 depths8(__m256i code) {
  const __m256i none = _mm256_cmpeq_epi32(code, _mm256_set1_epi32(static_cast<int>(kDepth24None)));
  const __m256 d = _mm256_div_ps(_mm256_cvtepi32_ps(code), _mm256_set1_ps(kScaleF));
  return _mm256_blendv_ps(d, _mm256_set1_ps(INFINITY), _mm256_castsi256_ps(none));
}

// Bits of the lanes where packing lost nothing (depth24_exact). Whether
// d == fl(code / M) without a division: no float lies exactly half an ulp
// from a code's k / M, so it is |d * M - code| <= M * ulp(d) / 2, and the
// fused d * M - code (rounded once) decides that as the exact value would:
// the two sides differ by at least 2^(e - 24) for d in [2^e, 2^(e + 1)),
// more than the rounding of a value below 1 moves it. The bound keeps d's
// sign, so no negative depth passes (and -0 does, as 0).
TW_AVX2_FMA inline int exact8(__m256i c, __m256 d, __m256 product, __m256 surface) {
  const __m256 code = _mm256_round_ps(product, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m256 off =
      _mm256_andnot_ps(_mm256_set1_ps(-0.0F), _mm256_fmsub_ps(d, _mm256_set1_ps(kScaleF), code));
  const __m256 half_ulps = _mm256_mul_ps(
      _mm256_and_ps(d, _mm256_castsi256_ps(_mm256_set1_epi32(static_cast<int>(0xFF800000U)))),
      _mm256_set1_ps(kScaleF / 16777216.0F));  // +-M * 2^e * 2^-24, exact
  const __m256i alpha = _mm256_set1_epi32(static_cast<int>(0xFF000000U));
  const __m256 opaque = _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(c, alpha), alpha));
  const int exact_surface =
      _mm256_movemask_ps(_mm256_and_ps(opaque, _mm256_cmp_ps(off, half_ulps, _CMP_LE_OQ)));
  const int on = _mm256_movemask_ps(surface);
  if (on == 0xFF) return exact_surface;  // the common case: all surfaces
  const int far = _mm256_movemask_ps(
      _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(d, _mm256_set1_ps(1.0F), _CMP_EQ_OQ),
                                _mm256_cmp_ps(d, _mm256_set1_ps(INFINITY), _CMP_EQ_OQ)),
                   _mm256_cmp_ps(d, d, _CMP_UNORD_Q)));
  const int clear =
      _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(c, _mm256_setzero_si256())));
  return (on & exact_surface) | (~on & clear & far);
}

// Background lanes of the source carry their colour into zr and gb here,
// but never win (their code is kDepth24None), so it never leaves.
TW_AVX2_FMA std::size_t pack_to_avx2(std::uint32_t* ozr, std::uint16_t* ogb,
                                     const std::uint32_t* uzr, const std::uint16_t* ugb,
                                     const std::uint8_t* s, const float* sz,
                                     std::size_t n) noexcept {
  const __m256i low8 = _mm256_set1_epi32(0xFF);
  // Green and blue of each pixel to the low 8 bytes of each 128-bit half.
  const __m256i gb_bytes =
      _mm256_setr_epi8(1, 2, 5, 6, 9, 10, 13, 14, -1, -1, -1, -1, -1, -1, -1, -1, 1, 2, 5, 6, 9, 10,
                       13, 14, -1, -1, -1, -1, -1, -1, -1, -1);
  std::size_t inexact = 0, i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 d = _mm256_loadu_ps(sz + i);
    const __m256i c = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    __m256 surface, product;
    const __m256i code = codes8(d, surface, product);
    inexact += static_cast<std::size_t>(__builtin_popcount(~exact8(c, d, product, surface) & 0xFF));
    const __m256i zr = _mm256_or_si256(_mm256_slli_epi32(code, 8), _mm256_and_si256(c, low8));
    const __m128i gb =
        _mm256_castsi256_si128(_mm256_permute4x64_epi64(_mm256_shuffle_epi8(c, gb_bytes), 0x08));
    __m256i take = _mm256_castps_si256(surface),
            up_zr = _mm256_set1_epi32(static_cast<int>(kBackgroundZr));
    __m128i up_gb = _mm_setzero_si128();
    if (uzr != nullptr) {
      up_zr = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(uzr + i));
      up_gb = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ugb + i));
      take = _mm256_cmpgt_epi32(_mm256_srli_epi32(up_zr, 8), code);  // a tie keeps upstream
    }
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(ozr + i), _mm256_blendv_epi8(up_zr, zr, take));
    const __m128i take16 =
        _mm_packs_epi32(_mm256_castsi256_si128(take), _mm256_extracti128_si256(take, 1));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(ogb + i), _mm_blendv_epi8(up_gb, gb, take16));
  }
  return inexact + pack_to_scalar(ozr + i, ogb + i, uzr != nullptr ? uzr + i : nullptr,
                                  ugb != nullptr ? ugb + i : nullptr, s + 4 * i, sz + i, n - i);
}

TW_AVX2 void unpack_avx2(std::uint8_t* o, float* oz, const std::uint32_t* zr,
                         const std::uint16_t* gb, std::size_t n) noexcept {
  const __m256i low8 = _mm256_set1_epi32(0xFF);
  const __m256i alpha = _mm256_set1_epi32(static_cast<int>(0xFF000000U));
  const __m256i none_code = _mm256_set1_epi32(static_cast<int>(kDepth24None));
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i w = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(zr + i));
    const __m256i g =
        _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(gb + i)));
    const __m256i code = _mm256_srli_epi32(w, 8);
    const __m256i none = _mm256_cmpeq_epi32(code, none_code);
    const __m256i c =
        _mm256_or_si256(_mm256_or_si256(_mm256_and_si256(w, low8), _mm256_slli_epi32(g, 8)), alpha);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(o + 4 * i), _mm256_andnot_si256(none, c));
    _mm256_storeu_ps(oz + i, depths8(code));
  }
  unpack_scalar(o + 4 * i, oz + i, zr + i, gb + i, n - i);
}

#undef TW_AVX2
#undef TW_AVX2_FMA

}  // namespace

std::uint32_t depth24_code(float depth) noexcept {
  if (!(depth < 1.0F)) return kDepth24None;  // 1 and beyond, +inf, NaN
  if (!(depth > 0.0F)) return 0;
  const float product = depth * kScaleF;  // rounded to float, as the vector kernel does
  return static_cast<std::uint32_t>(std::nearbyint(product));
}

float depth24_depth(std::uint32_t code) noexcept {
  return code == kDepth24None ? INFINITY : static_cast<float>(code) / kScaleF;
}

bool depth24_exact(const std::uint8_t* rgba, float depth) noexcept {
  const std::uint32_t code = depth24_code(depth);
  if (code == kDepth24None)
    return (rgba[0] | rgba[1] | rgba[2] | rgba[3]) == 0 &&
           (depth == 1.0F || depth == INFINITY || std::isnan(depth));
  return rgba[3] == 255 && depth24_depth(code) == depth;
}

std::size_t depth24_pack_to(std::uint32_t* out_zr, std::uint16_t* out_gb,
                            const std::uint32_t* up_zr, const std::uint16_t* up_gb,
                            const std::uint8_t* src, const float* src_depth, std::size_t n,
                            KernelLevel level) noexcept {
  return vector_kernels(level) ? pack_to_avx2(out_zr, out_gb, up_zr, up_gb, src, src_depth, n)
                               : pack_to_scalar(out_zr, out_gb, up_zr, up_gb, src, src_depth, n);
}

void depth24_unpack(std::uint8_t* out, float* out_depth, const std::uint32_t* zr,
                    const std::uint16_t* gb, std::size_t n, KernelLevel level) noexcept {
  if (vector_kernels(level)) return unpack_avx2(out, out_depth, zr, gb, n);
  unpack_scalar(out, out_depth, zr, gb, n);
}

// Through a small packed buffer on the stack, so the result is bit for bit
// what a packet would have carried.
std::size_t depth24_unpack_to(std::uint8_t* out, float* out_depth, const std::uint32_t* up_zr,
                              const std::uint16_t* up_gb, const std::uint8_t* src,
                              const float* src_depth, std::size_t n, KernelLevel level) noexcept {
  constexpr std::size_t kChunk = 256;
  std::uint32_t zr[kChunk];
  std::uint16_t gb[kChunk];
  std::size_t inexact = 0;
  for (std::size_t i = 0; i < n; i += kChunk) {
    const std::size_t m = n - i < kChunk ? n - i : kChunk;
    inexact += depth24_pack_to(zr, gb, up_zr != nullptr ? up_zr + i : nullptr,
                               up_gb != nullptr ? up_gb + i : nullptr, src + 4 * i, src_depth + i,
                               m, level);
    depth24_unpack(out + 4 * i, out_depth + i, zr, gb, m, level);
  }
  return inexact;
}

void depth24_fill_background(std::uint32_t* zr, std::uint16_t* gb, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    put32(zr, i, kBackgroundZr);
    gb[i] = 0;
  }
}

}  // namespace tw::compositor
