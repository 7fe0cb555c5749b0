// AVX2 kernels for the wide formats: RGBA16 over/under (4 pixels per step),
// bit-exact with the scalar loop (mul_un16 in 16-bit lanes, derivation
// below); RGBA32F over/under; depth for RGBA16 and RGBA32F (8 pixels per
// step).
#include <immintrin.h>

#include <cstring>

#include "flush_denormals.hpp"
#include "kernels_generic.hpp"
#include "narrow_avx2.hpp"
#include "tilewire/compositor/detail/kernels.hpp"

namespace tw::compositor {

namespace {

#define TW_AVX2 __attribute__((target("avx2")))

// The scalar form (fallback and vector tail): widen, then the RGBA16
// formula; an RGBA8 destination (`D`) is widened too, an RGBA8 output (`O`)
// is the result rounded once.
template <bool kOver, typename O = std::uint16_t, typename D = std::uint16_t>
void from8_generic(O* out, const D* d, const std::uint8_t* s, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t sv[4], dv[4];
    for (int c = 0; c < 4; ++c) {
      sv[c] = s[4 * i + c] * 257U;
      dv[c] = sizeof(D) == 1 ? d[4 * i + c] * 257U : d[4 * i + c];
    }
    const std::uint32_t inv = 65535U - (kOver ? sv[3] : dv[3]);
    for (int c = 0; c < 4; ++c) {
      std::uint32_t v = kOver ? sv[c] + mul_un16(dv[c], inv) : dv[c] + mul_un16(sv[c], inv);
      v = v > 65535U ? 65535U : v;
      if constexpr (sizeof(O) == 1) {
        const std::uint32_t t = v * 255U + 32767U;  // round(v / 257), as convert_pixels
        v = (t + (t >> 16) + 1U) >> 16;
      }
      out[4 * i + c] = static_cast<O>(v);
    }
  }
}

// Alpha (channel 3 of each 8-byte pixel) to all four channels.
TW_AVX2 inline __m256i alpha16(__m256i v) {
  const __m256i idx = _mm256_setr_epi8(6, 7, 6, 7, 6, 7, 6, 7, 14, 15, 14, 15, 14, 15, 14, 15, 6, 7,
                                       6, 7, 6, 7, 6, 7, 14, 15, 14, 15, 14, 15, 14, 15);
  return _mm256_shuffle_epi8(v, idx);
}

// x * y / 65535 exactly rounded on 16 channels, in 16-bit lanes. With the
// product P = H * 65536 + L (mulhi, mullo) and t = P + 32768:
//   t = H1 * 65536 + L1, L1 = L + 32768 (mod 2^16), H1 = H + (L >> 15);
//   (t + (t >> 16)) >> 16 = H1 + carry(L1 + H1).
// H1 never overflows (P <= 0xFFFE0001), and the carry is "L1 + H1 wrapped
// below L1", tested with an unsigned max.
TW_AVX2 inline __m256i mul_un16_256(__m256i x, __m256i y) {
  const __m256i h = _mm256_mulhi_epu16(x, y);
  const __m256i l = _mm256_mullo_epi16(x, y);
  const __m256i l1 = _mm256_add_epi16(l, _mm256_set1_epi16(static_cast<short>(0x8000)));
  const __m256i h1 = _mm256_add_epi16(h, _mm256_srli_epi16(l, 15));
  const __m256i sum = _mm256_add_epi16(l1, h1);
  // all ones where sum < l1 (unsigned): max(sum, l1) != sum
  const __m256i no_carry = _mm256_cmpeq_epi16(_mm256_max_epu16(sum, l1), sum);
  return _mm256_sub_epi16(h1, _mm256_xor_si256(no_carry, _mm256_set1_epi16(-1)));
}

TW_AVX2 void over_avx2(std::uint16_t* d, const std::uint16_t* s, std::size_t n) {
  const __m256i ones = _mm256_set1_epi16(-1);
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    const __m256i inv = _mm256_xor_si256(alpha16(vs), ones);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i),
                        _mm256_adds_epu16(vs, mul_un16_256(vd, inv)));
  }
  over_rgba16_generic(d + 4 * i, s + 4 * i, n - i);
}

TW_AVX2 void under_avx2(std::uint16_t* d, const std::uint16_t* s, std::size_t n) {
  const __m256i ones = _mm256_set1_epi16(-1);
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256i vd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + 4 * i));
    const __m256i ad = alpha16(vd);
    if (_mm256_movemask_epi8(_mm256_cmpeq_epi16(ad, ones)) == -1)
      continue;  // opaque: early termination
    const __m256i vs = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + 4 * i));
    const __m256i inv = _mm256_xor_si256(ad, ones);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + 4 * i),
                        _mm256_adds_epu16(vd, mul_un16_256(vs, inv)));
  }
  under_rgba16_generic(d + 4 * i, s + 4 * i, n - i);
}

// 4 RGBA8 pixels (16 bytes) widened exactly to RGBA16: v | v << 8.
TW_AVX2 inline __m256i widen4(const std::uint8_t* s) {
  const __m256i w = _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(s)));
  return _mm256_or_si256(w, _mm256_slli_epi16(w, 8));
}

// 4 pixels of the partial result: RGBA16 as they are, RGBA8 widened.
template <typename D>
TW_AVX2 inline __m256i load_partial(const D* d) {
  if constexpr (sizeof(D) == 1)
    return widen4(d);
  else
    return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d));
}

template <bool kOver>
TW_AVX2 inline __m256i blend16(__m256i vd, __m256i vs) {
  const __m256i ones = _mm256_set1_epi16(-1);
  if constexpr (kOver)
    return _mm256_adds_epu16(vs, mul_un16_256(vd, _mm256_xor_si256(alpha16(vs), ones)));
  else
    return _mm256_adds_epu16(vd, mul_un16_256(vs, _mm256_xor_si256(alpha16(vd), ones)));
}

// out = op(d, widen(s)) with d RGBA16 or RGBA8 (widened) and out RGBA16 or
// RGBA8 (rounded once): 8 pixels a step.
template <bool kOver, typename O, typename D>
TW_AVX2 void from8_avx2(O* out, const D* d, const std::uint8_t* s, std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i r0 = blend16<kOver>(load_partial(d + 4 * i), widen4(s + 4 * i));
    const __m256i r1 = blend16<kOver>(load_partial(d + 4 * i + 16), widen4(s + 4 * i + 16));
    if constexpr (sizeof(O) == 1) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + 4 * i),
                          pack_narrowed(narrow16_256(r0), narrow16_256(r1)));
    } else {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + 4 * i), r0);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + 4 * i + 16), r1);
    }
  }
  from8_generic<kOver>(out + 4 * i, d + 4 * i, s + 4 * i, n - i);
}

// Which of 8 pixels the source wins (same rule as the scalar depth_select).
TW_AVX2 inline __m256 depth_take(const float* sz, const float* dz, __m256& vs) {
  vs = _mm256_loadu_ps(sz);
  const __m256 vd = _mm256_loadu_ps(dz);
  const __m256 nearer = _mm256_cmp_ps(vs, vd, _CMP_LT_OQ);
  const __m256 fill =
      _mm256_and_ps(_mm256_cmp_ps(vd, vd, _CMP_UNORD_Q), _mm256_cmp_ps(vs, vs, _CMP_ORD_Q));
  return _mm256_or_ps(nearer, fill);
}

// Colour planes of `bytes_per_pixel` (8 or 16) bytes: one register holds
// 32 / bytes_per_pixel pixels; the per-pixel mask is spread over their lanes.
template <int kBytesPerPixel>
TW_AVX2 void depth_avx2(std::byte* d, float* dz, const std::byte* s, const float* sz, std::size_t n,
                        void (*tail)(std::byte*, float*, const std::byte*, const float*,
                                     std::size_t)) {
  constexpr int kPerReg = 32 / kBytesPerPixel;  // 4 (rgba16) or 2 (rgba32f)
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    __m256 vs;
    const __m256 take = depth_take(sz + i, dz + i, vs);
    if (_mm256_movemask_ps(take) == 0) continue;
    _mm256_storeu_ps(dz + i, _mm256_blendv_ps(_mm256_loadu_ps(dz + i), vs, take));
    for (int r = 0; r < 8 / kPerReg; ++r) {
      const __m256i idx = kPerReg == 4
                              ? _mm256_setr_epi32(4 * r, 4 * r, 4 * r + 1, 4 * r + 1, 4 * r + 2,
                                                  4 * r + 2, 4 * r + 3, 4 * r + 3)
                              : _mm256_setr_epi32(2 * r, 2 * r, 2 * r, 2 * r, 2 * r + 1, 2 * r + 1,
                                                  2 * r + 1, 2 * r + 1);
      const __m256 m = _mm256_permutevar8x32_ps(take, idx);
      auto* dp = reinterpret_cast<float*>(d + (i + static_cast<std::size_t>(r * kPerReg)) *
                                                  kBytesPerPixel);
      const auto* sp = reinterpret_cast<const float*>(
          s + (i + static_cast<std::size_t>(r * kPerReg)) * kBytesPerPixel);
      _mm256_storeu_ps(dp, _mm256_blendv_ps(_mm256_loadu_ps(dp), _mm256_loadu_ps(sp), m));
    }
  }
  tail(d + i * kBytesPerPixel, dz + i, s + i * kBytesPerPixel, sz + i, n - i);
}

// RGBA32F over/under, 2 pixels per register: the same multiply, add and
// clamp at 1.0 as the scalar loop, separately rounded (no FMA), so the same
// bits.
TW_AVX2 inline __m256 alpha32f(__m256 v) {
  return _mm256_shuffle_ps(v, v, 0xFF);
}

// front + back * (1 - front alpha), saturated at 1.0: `over` puts the
// source in front, `under` the destination.
TW_AVX2 inline __m256 front_over_back32f(__m256 front, __m256 back) {
  const __m256 one = _mm256_set1_ps(1.0F);
  const __m256 r = _mm256_add_ps(front, _mm256_mul_ps(back, _mm256_sub_ps(one, alpha32f(front))));
  // sat1(v) = v > 1 ? 1 : v, NaN kept: blend on the ordered compare.
  return _mm256_blendv_ps(r, one, _mm256_cmp_ps(r, one, _CMP_GT_OQ));
}

TW_AVX2 void over32f_avx2(float* d, const float* s, std::size_t n) {
  std::size_t i = 0;
  for (; i + 2 <= n; i += 2) {
    const __m256 vs = _mm256_loadu_ps(s + 4 * i), vd = _mm256_loadu_ps(d + 4 * i);
    _mm256_storeu_ps(d + 4 * i, front_over_back32f(vs, vd));
  }
  over_rgba32f_generic(d + 4 * i, s + 4 * i, n - i);
}

TW_AVX2 void under32f_avx2(float* d, const float* s, std::size_t n) {
  std::size_t i = 0;
  for (; i + 2 <= n; i += 2) {
    const __m256 vs = _mm256_loadu_ps(s + 4 * i), vd = _mm256_loadu_ps(d + 4 * i);
    _mm256_storeu_ps(d + 4 * i, front_over_back32f(vd, vs));
  }
  under_rgba32f_generic(d + 4 * i, s + 4 * i, n - i);
}

// best_kernel_level() is above scalar only on CPUs with AVX2 (and honours
// TW_KERNEL_LEVEL=scalar).
bool has_avx2() {
  return best_kernel_level() != KernelLevel::scalar;
}

// The six fused entry points: one template, the CPU's level chosen here.
template <bool kOver, typename O, typename D>
void fused(O* out, const D* d, const std::uint8_t* s, std::size_t n) noexcept {
  if (has_avx2()) return from8_avx2<kOver>(out, d, s, n);
  from8_generic<kOver>(out, d, s, n);
}

}  // namespace

void depth_rgba16(std::uint16_t* d, float* dz, const std::uint16_t* s, const float* sz,
                  std::size_t n) noexcept {
  if (!has_avx2()) return depth_rgba16_generic(d, dz, s, sz, n);
  depth_avx2<8>(
      reinterpret_cast<std::byte*>(d), dz, reinterpret_cast<const std::byte*>(s), sz, n,
      [](std::byte* dd, float* ddz, const std::byte* ss, const float* ssz, std::size_t m) {
        depth_rgba16_generic(reinterpret_cast<std::uint16_t*>(dd), ddz,
                             reinterpret_cast<const std::uint16_t*>(ss), ssz, m);
      });
}

void depth_rgba32f(float* d, float* dz, const float* s, const float* sz, std::size_t n) noexcept {
  if (!has_avx2()) return depth_rgba32f_generic(d, dz, s, sz, n);
  depth_avx2<16>(
      reinterpret_cast<std::byte*>(d), dz, reinterpret_cast<const std::byte*>(s), sz, n,
      [](std::byte* dd, float* ddz, const std::byte* ss, const float* ssz, std::size_t m) {
        depth_rgba32f_generic(reinterpret_cast<float*>(dd), ddz, reinterpret_cast<const float*>(ss),
                              ssz, m);
      });
}

void over_rgba32f(float* d, const float* s, std::size_t n) noexcept {
  const detail::FlushDenormals ftz;
  if (has_avx2()) return over32f_avx2(d, s, n);
  over_rgba32f_generic(d, s, n);
}

void under_rgba32f(float* d, const float* s, std::size_t n) noexcept {
  const detail::FlushDenormals ftz;
  if (has_avx2()) return under32f_avx2(d, s, n);
  under_rgba32f_generic(d, s, n);
}

void over_rgba16(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept {
  if (has_avx2()) return over_avx2(d, s, n);
  over_rgba16_generic(d, s, n);
}

void under_rgba16(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept {
  if (has_avx2()) return under_avx2(d, s, n);
  under_rgba16_generic(d, s, n);
}

void over_rgba16_from8_to(std::uint16_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                          std::size_t n) noexcept {
  fused<true>(out, dst, src, n);
}
void under_rgba16_from8_to(std::uint16_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                           std::size_t n) noexcept {
  fused<false>(out, dst, src, n);
}
void over_rgba16_from8x8_to(std::uint16_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                            std::size_t n) noexcept {
  fused<true>(out, dst, src, n);
}
void under_rgba16_from8x8_to(std::uint16_t* out, const std::uint8_t* dst, const std::uint8_t* src,
                             std::size_t n) noexcept {
  fused<false>(out, dst, src, n);
}
void over_rgba8_from16_to(std::uint8_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                          std::size_t n) noexcept {
  fused<true>(out, dst, src, n);
}
void under_rgba8_from16_to(std::uint8_t* out, const std::uint16_t* dst, const std::uint8_t* src,
                           std::size_t n) noexcept {
  fused<false>(out, dst, src, n);
}

}  // namespace tw::compositor
