// RGBA8 kernels: the scalar reference and AVX2 / AVX-512BW versions of the
// same arithmetic. The SIMD forms compute mul_un8 as mulhi(x*y + 128, 257),
// which equals ((t >> 8) + t) >> 8 for every t a product of two bytes can
// reach, so they are bit-exact with the scalar loop (tested exhaustively).
#include <immintrin.h>

#include <cmath>

#include <algorithm>
#include <cstring>

#include "kernels_generic.hpp"
#include "tilewire/compositor/detail/kernels.hpp"

namespace tw::compositor {

namespace {

// Every kernel is out-of-place, o = op(d, s); the in-place entry points pass
// o == d. Where under skips an opaque pixel, an out-of-place call still
// copies it.

inline std::uint8_t sat8(std::uint32_t v) {
  return static_cast<std::uint8_t>(v > 255 ? 255 : v);
}

void over_scalar(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i, o += 4, d += 4, s += 4) {
    const std::uint32_t inv = 255U - s[3];
    for (int c = 0; c < 4; ++c)
      o[c] = sat8(s[c] + mul_un8(d[c], inv));
  }
}
void under_scalar(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i, o += 4, d += 4, s += 4) {
    const std::uint32_t inv = 255U - d[3];
    if (inv == 0) {  // already opaque: front-to-back stops touching it
      if (o != d) std::memcpy(o, d, 4);
      continue;
    }
    for (int c = 0; c < 4; ++c)
      o[c] = sat8(d[c] + mul_un8(s[c], inv));
  }
}
void max_scalar(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < 4 * n; ++i)
    o[i] = std::max(d[i], s[i]);
}
void add_scalar(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
  for (std::size_t i = 0; i < 4 * n; ++i)
    o[i] = sat8(std::uint32_t{d[i]} + s[i]);
}

// ---- AVX2: 8 pixels per step ----------------------------------------------

#define TW_AVX2 __attribute__((target("avx2")))

// 255 - alpha of each pixel in the low byte of both its 16-bit words (high
// bytes zero), for mul_inv_un8_256.
TW_AVX2 inline __m256i inv_alpha16_256(__m256i v) {
  const __m256i idx = _mm256_setr_epi8(3, -1, 3, -1, 7, -1, 7, -1, 11, -1, 11, -1, 15, -1, 15, -1,
                                       3, -1, 3, -1, 7, -1, 7, -1, 11, -1, 11, -1, 15, -1, 15, -1);
  return _mm256_xor_si256(_mm256_shuffle_epi8(v, idx), _mm256_set1_epi16(0xff));
}
// x * a / 255 exactly rounded, per byte, with `a16` from inv_alpha16_256:
// the even and odd bytes are multiplied in place as 16-bit words, so no
// unpack or pack (the shuffle port bounds the unpacking version in cache).
TW_AVX2 inline __m256i mul_inv_un8_256(__m256i x, __m256i a16) {
  const __m256i lo_bytes = _mm256_set1_epi16(0xff);
  const __m256i c128 = _mm256_set1_epi16(128);
  const __m256i c257 = _mm256_set1_epi16(257);
  __m256i even = _mm256_mullo_epi16(_mm256_and_si256(x, lo_bytes), a16);
  __m256i odd = _mm256_mullo_epi16(_mm256_srli_epi16(x, 8), a16);
  even = _mm256_mulhi_epu16(_mm256_add_epi16(even, c128), c257);
  odd = _mm256_mulhi_epu16(_mm256_add_epi16(odd, c128), c257);
  return _mm256_or_si256(even, _mm256_slli_epi16(odd, 8));
}
TW_AVX2 inline __m256i load256(const std::uint8_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}
TW_AVX2 inline void store256(std::uint8_t* p, __m256i v) {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v);
}

TW_AVX2 void over_avx2(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s,
                       std::size_t n) {
  std::size_t i = 0;
  // Two independent blocks per step: more loads in flight out of cache.
  for (; i + 16 <= n; i += 16) {
    const __m256i vs0 = load256(s + 4 * i), vs1 = load256(s + 4 * i + 32);
    const __m256i vd0 = load256(d + 4 * i), vd1 = load256(d + 4 * i + 32);
    store256(o + 4 * i, _mm256_adds_epu8(vs0, mul_inv_un8_256(vd0, inv_alpha16_256(vs0))));
    store256(o + 4 * i + 32, _mm256_adds_epu8(vs1, mul_inv_un8_256(vd1, inv_alpha16_256(vs1))));
  }
  for (; i + 8 <= n; i += 8) {
    const __m256i vs = load256(s + 4 * i);
    const __m256i vd = load256(d + 4 * i);
    store256(o + 4 * i, _mm256_adds_epu8(vs, mul_inv_un8_256(vd, inv_alpha16_256(vs))));
  }
  over_scalar(o + 4 * i, d + 4 * i, s + 4 * i, n - i);
}
TW_AVX2 void under_avx2(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s,
                        std::size_t n) {
  std::size_t i = 0;
  // Two blocks per step, as over. Sixteen opaque pixels: nothing behind them
  // can show (early termination: the source is not even read). A block with
  // some opaque pixels needs no test: 255 - alpha = 0 there keeps them.
  for (; i + 16 <= n; i += 16) {
    const __m256i vd0 = load256(d + 4 * i), vd1 = load256(d + 4 * i + 32);
    const __m256i inv0 = inv_alpha16_256(vd0), inv1 = inv_alpha16_256(vd1);
    if (_mm256_testz_si256(_mm256_or_si256(inv0, inv1), _mm256_or_si256(inv0, inv1))) {
      if (o != d) {
        store256(o + 4 * i, vd0);
        store256(o + 4 * i + 32, vd1);
      }
      continue;
    }
    const __m256i vs0 = load256(s + 4 * i), vs1 = load256(s + 4 * i + 32);
    store256(o + 4 * i, _mm256_adds_epu8(vd0, mul_inv_un8_256(vs0, inv0)));
    store256(o + 4 * i + 32, _mm256_adds_epu8(vd1, mul_inv_un8_256(vs1, inv1)));
  }
  for (; i + 8 <= n; i += 8) {
    const __m256i vd = load256(d + 4 * i);
    const __m256i inv = inv_alpha16_256(vd);
    if (_mm256_testz_si256(inv, inv)) {
      if (o != d) store256(o + 4 * i, vd);
      continue;
    }
    const __m256i vs = load256(s + 4 * i);
    store256(o + 4 * i, _mm256_adds_epu8(vd, mul_inv_un8_256(vs, inv)));
  }
  under_scalar(o + 4 * i, d + 4 * i, s + 4 * i, n - i);
}
TW_AVX2 void max_avx2(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s,
                      std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8)
    store256(o + 4 * i, _mm256_max_epu8(load256(d + 4 * i), load256(s + 4 * i)));
  max_scalar(o + 4 * i, d + 4 * i, s + 4 * i, n - i);
}
TW_AVX2 void add_avx2(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s,
                      std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8)
    store256(o + 4 * i, _mm256_adds_epu8(load256(d + 4 * i), load256(s + 4 * i)));
  add_scalar(o + 4 * i, d + 4 * i, s + 4 * i, n - i);
}

// Depth, 8 pixels per step: the source wins where it is nearer, or where the
// destination has no surface (NaN) and the source has one; one compare mask
// per pixel selects its depth and its 4 colour bytes together.
TW_AVX2 void depth_avx2(std::uint8_t* d, float* dz, const std::uint8_t* s, const float* sz,
                        std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 vs = _mm256_loadu_ps(sz + i);
    const __m256 vd = _mm256_loadu_ps(dz + i);
    const __m256 nearer = _mm256_cmp_ps(vs, vd, _CMP_LT_OQ);
    const __m256 fill =
        _mm256_and_ps(_mm256_cmp_ps(vd, vd, _CMP_UNORD_Q), _mm256_cmp_ps(vs, vs, _CMP_ORD_Q));
    const __m256 take = _mm256_or_ps(nearer, fill);
    if (_mm256_movemask_ps(take) == 0) continue;
    _mm256_storeu_ps(dz + i, _mm256_blendv_ps(vd, vs, take));
    const __m256i c =
        _mm256_blendv_epi8(load256(d + 4 * i), load256(s + 4 * i), _mm256_castps_si256(take));
    store256(d + 4 * i, c);
  }
  depth_rgba8_generic(d + 4 * i, dz + i, s + 4 * i, sz + i, n - i);
}

// The same out of place in one pass (upstream, this rank's pixels, the
// outgoing packet); `d` null is background: colour 0, depth +inf.
TW_AVX2 void depth_to_avx2(std::uint8_t* o, float* oz, const std::uint8_t* d, const float* dz,
                           const std::uint8_t* s, const float* sz, std::size_t n) {
  const __m256 inf = _mm256_set1_ps(INFINITY);
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 vs = _mm256_loadu_ps(sz + i);
    const __m256 vd = d != nullptr ? _mm256_loadu_ps(dz + i) : inf;
    const __m256 nearer = _mm256_cmp_ps(vs, vd, _CMP_LT_OQ);
    const __m256 fill =
        _mm256_and_ps(_mm256_cmp_ps(vd, vd, _CMP_UNORD_Q), _mm256_cmp_ps(vs, vs, _CMP_ORD_Q));
    const __m256 take = _mm256_or_ps(nearer, fill);
    _mm256_storeu_ps(oz + i, _mm256_blendv_ps(vd, vs, take));
    const __m256i dc = d != nullptr ? load256(d + 4 * i) : _mm256_setzero_si256();
    store256(o + 4 * i, _mm256_blendv_epi8(dc, load256(s + 4 * i), _mm256_castps_si256(take)));
  }
  depth_rgba8_to_generic(o + 4 * i, oz + i, d != nullptr ? d + 4 * i : nullptr,
                         d != nullptr ? dz + i : nullptr, s + 4 * i, sz + i, n - i);
}

// ---- AVX-512BW: 16 pixels per step, masked tail --------------------------

#define TW_AVX512 __attribute__((target("avx512f,avx512bw")))

// As inv_alpha16_256 and mul_inv_un8_256, 16 pixels at a time.
TW_AVX512 inline __m512i inv_alpha16_512(__m512i v) {
  const __m512i idx = _mm512_set4_epi32(static_cast<int>(0xff0fff0f), static_cast<int>(0xff0bff0b),
                                        static_cast<int>(0xff07ff07), static_cast<int>(0xff03ff03));
  return _mm512_xor_si512(_mm512_shuffle_epi8(v, idx), _mm512_set1_epi16(0xff));
}
TW_AVX512 inline __m512i mul_inv_un8_512(__m512i x, __m512i a16) {
  const __m512i lo_bytes = _mm512_set1_epi16(0xff);
  const __m512i c128 = _mm512_set1_epi16(128);
  const __m512i c257 = _mm512_set1_epi16(257);
  __m512i even = _mm512_mullo_epi16(_mm512_and_si512(x, lo_bytes), a16);
  __m512i odd = _mm512_mullo_epi16(_mm512_srli_epi16(x, 8), a16);
  even = _mm512_mulhi_epu16(_mm512_add_epi16(even, c128), c257);
  odd = _mm512_mulhi_epu16(_mm512_add_epi16(odd, c128), c257);
  return _mm512_or_si512(even, _mm512_slli_epi16(odd, 8));
}
// Mask of the bytes of the first `pixels` (<= 16) pixels.
TW_AVX512 inline __mmask64 tail_mask(std::size_t pixels) {
  return pixels >= 16 ? ~__mmask64{0} : ((__mmask64{1} << (4 * pixels)) - 1);
}

// Full 16-pixel blocks use plain loads and stores; only the tail is masked
// (masked stores to memory are slow on some cores, Zen 4 among them: 2-3x
// on a frame that is not in cache, measured with out-of-cache frames).
#define TW_AVX512_LOOP(BODY)                                  \
  std::size_t i = 0;                                          \
  for (; i + 16 <= n; i += 16) {                              \
    const __m512i vs = _mm512_loadu_si512(s + 4 * i);         \
    const __m512i vd = _mm512_loadu_si512(d + 4 * i);         \
    BODY(_mm512_storeu_si512(o + 4 * i, r), ~__mmask64{0});   \
  }                                                           \
  if (i < n) {                                                \
    const __mmask64 m = tail_mask(n - i);                     \
    const __m512i vs = _mm512_maskz_loadu_epi8(m, s + 4 * i); \
    const __m512i vd = _mm512_maskz_loadu_epi8(m, d + 4 * i); \
    BODY(_mm512_mask_storeu_epi8(o + 4 * i, m, r), m);        \
  }

TW_AVX512 void over_avx512(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s,
                           std::size_t n) {
#define TW_OVER(STORE, M)                                                             \
  {                                                                                   \
    const __m512i r = _mm512_adds_epu8(vs, mul_inv_un8_512(vd, inv_alpha16_512(vs))); \
    STORE;                                                                            \
  }
  TW_AVX512_LOOP(TW_OVER);
#undef TW_OVER
}
TW_AVX512
void under_avx512(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
// All (masked-in) pixels opaque: early termination, nothing behind shows.
#define TW_UNDER(STORE, M)                                              \
  {                                                                     \
    const __m512i inv = inv_alpha16_512(vd);                            \
    if ((_mm512_test_epi8_mask(inv, inv) & (M)) == 0) {                 \
      if (o != d) {                                                     \
        const __m512i r = vd;                                           \
        STORE;                                                          \
      }                                                                 \
    } else {                                                            \
      const __m512i r = _mm512_adds_epu8(vd, mul_inv_un8_512(vs, inv)); \
      STORE;                                                            \
    }                                                                   \
  }
  TW_AVX512_LOOP(TW_UNDER);
#undef TW_UNDER
}
TW_AVX512
void max_avx512(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
#define TW_MAX(STORE, M)                       \
  {                                            \
    const __m512i r = _mm512_max_epu8(vd, vs); \
    STORE;                                     \
  }
  TW_AVX512_LOOP(TW_MAX);
#undef TW_MAX
}
TW_AVX512
void add_avx512(std::uint8_t* o, const std::uint8_t* d, const std::uint8_t* s, std::size_t n) {
#define TW_ADD(STORE, M)                        \
  {                                             \
    const __m512i r = _mm512_adds_epu8(vd, vs); \
    STORE;                                      \
  }
  TW_AVX512_LOOP(TW_ADD);
#undef TW_ADD
}
#undef TW_AVX512_LOOP

KernelLevel resolve(KernelLevel l) noexcept {
  return l == KernelLevel::best ? best_kernel_level() : l;
}

}  // namespace

#define TW_DISPATCH(name)                                                                   \
  void name##_rgba8_to(std::uint8_t* out, const std::uint8_t* dst, const std::uint8_t* src, \
                       std::size_t n, KernelLevel l) noexcept {                             \
    switch (resolve(l)) {                                                                   \
      case KernelLevel::avx512bw:                                                           \
        return name##_avx512(out, dst, src, n);                                             \
      case KernelLevel::avx2:                                                               \
        return name##_avx2(out, dst, src, n);                                               \
      default:                                                                              \
        return name##_scalar(out, dst, src, n);                                             \
    }                                                                                       \
  }                                                                                         \
  void name##_rgba8(std::uint8_t* dst, const std::uint8_t* src, std::size_t n,              \
                    KernelLevel l) noexcept {                                               \
    name##_rgba8_to(dst, dst, src, n, l);                                                   \
  }
TW_DISPATCH(over)
TW_DISPATCH(under)
TW_DISPATCH(max)
TW_DISPATCH(add)
#undef TW_DISPATCH

void depth_rgba8_to(std::uint8_t* out, float* out_depth, const std::uint8_t* dst,
                    const float* dst_depth, const std::uint8_t* src, const float* src_depth,
                    std::size_t n) noexcept {
  if (resolve(KernelLevel::best) != KernelLevel::scalar)
    return depth_to_avx2(out, out_depth, dst, dst_depth, src, src_depth, n);
  depth_rgba8_to_generic(out, out_depth, dst, dst_depth, src, src_depth, n);
}

void depth_rgba8(std::uint8_t* dst, float* dst_depth, const std::uint8_t* src,
                 const float* src_depth, std::size_t n) noexcept {
  if (resolve(KernelLevel::best) != KernelLevel::scalar)
    return depth_avx2(dst, dst_depth, src, src_depth, n);
  depth_rgba8_generic(dst, dst_depth, src, src_depth, n);
}

}  // namespace tw::compositor
