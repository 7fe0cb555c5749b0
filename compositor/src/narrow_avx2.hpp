// Exactly rounded RGBA16 -> RGBA8 in AVX2 registers, shared by the
// conversion loop and the kernels that composite wide and round once.
#pragma once

#include <immintrin.h>

namespace tw::compositor {

// round(v / 257) on 16 lanes, the result in the low byte of each lane:
// round(v / 257) = (v * 255 + 32895) >> 16 for every 16-bit v (checked
// exhaustively by the tests), and with v * 255 = H * 65536 + L (mulhi,
// mullo) that is H plus the carry of L + 32895, i.e. H + (L >= 32641).
__attribute__((target("avx2"))) inline __m256i narrow16_256(__m256i v) {
  const __m256i k255 = _mm256_set1_epi16(255);
  const __m256i h = _mm256_mulhi_epu16(v, k255);
  const __m256i l = _mm256_mullo_epi16(v, k255);
  const __m256i carry = _mm256_cmpeq_epi16(_mm256_max_epu16(l, _mm256_set1_epi16(32641)), l);
  return _mm256_sub_epi16(h, carry);
}

// Two registers of narrowed lanes (8 pixels) packed to 32 bytes in order.
__attribute__((target("avx2"))) inline __m256i pack_narrowed(__m256i lo, __m256i hi) {
  return _mm256_permute4x64_epi64(_mm256_packus_epi16(lo, hi), 0xD8);
}

}  // namespace tw::compositor
