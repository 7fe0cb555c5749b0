// The candidate search, eight sources a step in AVX2: the scalar search's
// clip, tile span, overlap and key in 32-bit lanes, the same list in the
// same order. The sources are 28-byte records, so eight are loaded as eight
// rows and transposed (cheaper here than seven gathers); the kept ones are
// written as 32-byte candidates, each lane's row stored at the list's end and
// the end moved on only if the lane is kept (no branch a source; with two
// lists, at both ends, cheaper than choosing one).
#include <immintrin.h>

#include <cstddef>

#include "candidates.hpp"

namespace tw::routing::detail {

namespace {

#define TW_AVX2 __attribute__((target("avx2")))
#define TW_AVX2_INLINE __attribute__((target("avx2"), always_inline)) inline

static_assert(sizeof(Source) == 28 && offsetof(Source, rank) == 0 && offsetof(Source, rect) == 4 &&
                  offsetof(Source, layer) == 20 && offsetof(Source, image) == 24,
              "the vector pass reads Source as seven int32 fields");
static_assert(offsetof(Candidate, key) == 0 && sizeof(Layout::TileSpan) == 16,
              "the vector pass writes Candidate as eight int32 fields");

// An 8x8 transpose of 32-bit lanes: v[i] lane j becomes v[j] lane i.
// Written out: the compiler keeps the loops' arrays on the stack.
TW_AVX2_INLINE void transpose8(__m256i (&v)[8]) noexcept {
  const __m256i t0 = _mm256_unpacklo_epi32(v[0], v[1]), t1 = _mm256_unpackhi_epi32(v[0], v[1]);
  const __m256i t2 = _mm256_unpacklo_epi32(v[2], v[3]), t3 = _mm256_unpackhi_epi32(v[2], v[3]);
  const __m256i t4 = _mm256_unpacklo_epi32(v[4], v[5]), t5 = _mm256_unpackhi_epi32(v[4], v[5]);
  const __m256i t6 = _mm256_unpacklo_epi32(v[6], v[7]), t7 = _mm256_unpackhi_epi32(v[6], v[7]);
  const __m256i u0 = _mm256_unpacklo_epi64(t0, t2), u1 = _mm256_unpackhi_epi64(t0, t2);
  const __m256i u2 = _mm256_unpacklo_epi64(t1, t3), u3 = _mm256_unpackhi_epi64(t1, t3);
  const __m256i u4 = _mm256_unpacklo_epi64(t4, t6), u5 = _mm256_unpackhi_epi64(t4, t6);
  const __m256i u6 = _mm256_unpacklo_epi64(t5, t7), u7 = _mm256_unpackhi_epi64(t5, t7);
  v[0] = _mm256_permute2x128_si256(u0, u4, 0x20);
  v[1] = _mm256_permute2x128_si256(u1, u5, 0x20);
  v[2] = _mm256_permute2x128_si256(u2, u6, 0x20);
  v[3] = _mm256_permute2x128_si256(u3, u7, 0x20);
  v[4] = _mm256_permute2x128_si256(u0, u4, 0x31);
  v[5] = _mm256_permute2x128_si256(u1, u5, 0x31);
  v[6] = _mm256_permute2x128_si256(u2, u6, 0x31);
  v[7] = _mm256_permute2x128_si256(u3, u7, 0x31);
}

// Record r of eight from `at`, and the first 4 bytes of the next.
TW_AVX2_INLINE __m256i load_record(const std::byte* at, int r) noexcept {
  return _mm256_loadu_si256(
      reinterpret_cast<const __m256i*>(at + static_cast<std::size_t>(r) * sizeof(Source)));
}

// Divider's quotient in every lane: (n + mulhi(n, low)) >> shift.
struct LaneDivider {
  __m256i low;
  __m128i shift;
};
TW_AVX2_INLINE LaneDivider lanes_of(const Divider& d) noexcept {
  return {_mm256_set1_epi32(static_cast<int>(d.low_multiplier())), _mm_cvtsi32_si128(d.shift())};
}
TW_AVX2_INLINE __m256i divide(__m256i n, const LaneDivider& d) noexcept {
  const __m256i even = _mm256_srli_epi64(_mm256_mul_epu32(n, d.low), 32);
  const __m256i odd = _mm256_mul_epu32(_mm256_srli_epi64(n, 32), d.low);
  const __m256i high = _mm256_blend_epi32(even, odd, 0xAA);
  return _mm256_srl_epi32(_mm256_add_epi32(n, high), d.shift);
}

// a < b as unsigned 32-bit lanes.
TW_AVX2_INLINE __m256i below_unsigned(__m256i a, __m256i b) noexcept {
  const __m256i bias = _mm256_set1_epi32(static_cast<int>(0x8000'0000U));
  return _mm256_cmpgt_epi32(_mm256_xor_si256(b, bias), _mm256_xor_si256(a, bias));
}

// One list being written: where its next candidate goes.
struct Writer {
  Candidate* list;
  std::uint64_t* keys;
  std::size_t size;
};
// Row j goes to the end of `w`, which moves on if bit j of `kept` is set.
TW_AVX2_INLINE void emit(Writer& w, __m256i row, unsigned kept, int j) noexcept {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(w.list + w.size), row);
  _mm_storel_epi64(reinterpret_cast<__m128i*>(w.keys + w.size), _mm256_castsi256_si128(row));
  w.size += (kept >> j) & 1U;
}
TW_AVX2_INLINE void emit8(Writer& w, const __m256i (&row)[8], unsigned kept) noexcept {
  emit(w, row[0], kept, 0);
  emit(w, row[1], kept, 1);
  emit(w, row[2], kept, 2);
  emit(w, row[3], kept, 3);
  emit(w, row[4], kept, 4);
  emit(w, row[5], kept, 5);
  emit(w, row[6], kept, 6);
  emit(w, row[7], kept, 7);
}
}  // namespace

TW_AVX2 void find_candidates_avx2(const Layout& layout, Order order, const CandidateSearch& search,
                                  Candidates& turned, Candidates* plain) {
  const std::size_t n = layout.sources.size();
  turned.start(n);
  if (plain != nullptr) plain->start(n);
  Writer to_turned{turned.storage(), turned.key_storage(), 0};
  Writer to_plain{plain != nullptr ? plain->storage() : nullptr,
                  plain != nullptr ? plain->key_storage() : nullptr, 0};

  const SpanOf span_of(layout);
  const LaneDivider div_x = lanes_of(span_of.x()), div_y = lanes_of(span_of.y());
  const __m256i zero = _mm256_setzero_si256(), one = _mm256_set1_epi32(1);
  const __m256i vds_w = _mm256_set1_epi32(layout.vds_width);
  const __m256i vds_h = _mm256_set1_epi32(layout.vds_height);
  const __m256i ax0 = _mm256_set1_epi32(search.area.tx0), ay0 = _mm256_set1_epi32(search.area.ty0);
  const __m256i ax1 = _mm256_set1_epi32(search.area.tx1), ay1 = _mm256_set1_epi32(search.area.ty1);
  const Rect pixels = pixels_of(layout, search.area);
  const __m256i px0 = _mm256_set1_epi32(pixels.x), py0 = _mm256_set1_epi32(pixels.y);
  const __m256i px1 = _mm256_set1_epi32(pixels.right()), py1 = _mm256_set1_epi32(pixels.bottom());
  // The key in two words (key_of): high = the layer flipped (none by rank),
  // low = rank and image; back to front complements both.
  const __m256i layer_flip = _mm256_set1_epi32(0x7FFF'FFFF);
  const __m256i has_layer = order == Order::by_rank ? zero : _mm256_set1_epi32(-1);
  const __m256i reverse = order == Order::back_to_front ? _mm256_set1_epi32(-1) : zero;
  const __m256i image_bits = _mm256_set1_epi32(0xFF);
  const __m256i split_hi = _mm256_set1_epi32(static_cast<int>(search.split >> 32));
  const __m256i split_lo = _mm256_set1_epi32(static_cast<int>(search.split & 0xFFFF'FFFFU));
  // Source indices in 32 bits: a layout holds fewer than 2^31 sources
  // (kMaxRanks images of kMaxImagesPerRank at most), and a skip past them
  // matches none.
  const __m256i skip = _mm256_set1_epi32(search.skip < n ? static_cast<int>(search.skip) : -1);
  __m256i index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i eight = _mm256_set1_epi32(8);

  const auto* bytes = reinterpret_cast<const std::byte*>(layout.sources.data());
  std::size_t i = 0;
  // Each row's 32-byte load takes 4 bytes of the next record: stop a record
  // short of the end and let the scalar search finish.
  for (; i + 8 < n; i += 8, index = _mm256_add_epi32(index, eight)) {
    const std::byte* at = bytes + i * sizeof(Source);
    __m256i v[8] = {load_record(at, 0), load_record(at, 1), load_record(at, 2), load_record(at, 3),
                    load_record(at, 4), load_record(at, 5), load_record(at, 6), load_record(at, 7)};
    transpose8(v);
    const __m256i rank = v[0], x = v[1], y = v[2], w = v[3], h = v[4], layer = v[5], image = v[6];
    // Most sources of a small area's search miss its pixels: a group of
    // eight that all do is passed over before any division.
    const __m256i right = _mm256_add_epi32(x, w), bottom = _mm256_add_epi32(y, h);
    const __m256i near = _mm256_and_si256(
        _mm256_and_si256(_mm256_cmpgt_epi32(px1, x), _mm256_cmpgt_epi32(right, px0)),
        _mm256_and_si256(_mm256_cmpgt_epi32(py1, y), _mm256_cmpgt_epi32(bottom, py0)));
    if (_mm256_movemask_ps(_mm256_castsi256_ps(near)) == 0) continue;
    // Clipped to the VDS (intersect), then its tiles and their overlap with the area.
    const __m256i cx0 = _mm256_max_epi32(x, zero), cy0 = _mm256_max_epi32(y, zero);
    const __m256i cx1 = _mm256_min_epi32(right, vds_w);
    const __m256i cy1 = _mm256_min_epi32(bottom, vds_h);
    const __m256i tx0 = _mm256_max_epi32(divide(cx0, div_x), ax0);
    const __m256i ty0 = _mm256_max_epi32(divide(cy0, div_y), ay0);
    const __m256i tx1 =
        _mm256_min_epi32(_mm256_add_epi32(divide(_mm256_sub_epi32(cx1, one), div_x), one), ax1);
    const __m256i ty1 =
        _mm256_min_epi32(_mm256_add_epi32(divide(_mm256_sub_epi32(cy1, one), div_y), one), ay1);
    const __m256i on_vds =
        _mm256_and_si256(_mm256_cmpgt_epi32(cx1, cx0), _mm256_cmpgt_epi32(cy1, cy0));
    const __m256i meets =
        _mm256_and_si256(_mm256_cmpgt_epi32(tx1, tx0), _mm256_cmpgt_epi32(ty1, ty0));
    const __m256i keep =
        _mm256_andnot_si256(_mm256_cmpeq_epi32(index, skip), _mm256_and_si256(on_vds, meets));
    const auto kept = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(keep)));
    if (kept == 0) continue;

    __m256i hi =
        _mm256_xor_si256(_mm256_and_si256(_mm256_xor_si256(layer, layer_flip), has_layer), reverse);
    __m256i lo = _mm256_xor_si256(
        _mm256_or_si256(_mm256_slli_epi32(rank, 8), _mm256_and_si256(image, image_bits)), reverse);
    __m256i turn = _mm256_set1_epi32(-1);
    if (plain != nullptr)
      turn = _mm256_or_si256(
          below_unsigned(hi, split_hi),
          _mm256_and_si256(_mm256_cmpeq_epi32(hi, split_hi), below_unsigned(lo, split_lo)));
    hi = _mm256_xor_si256(hi, turn);
    lo = _mm256_xor_si256(lo, turn);
    const auto turned_bits = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(turn)));

    __m256i row[8] = {lo, hi, rank, tx0, ty0, tx1, ty1, zero};
    transpose8(row);
    if (plain == nullptr) {
      emit8(to_turned, row, kept);
    } else {  // every row to both lists, each moving on for its own (no select a lane)
      emit8(to_turned, row, kept & turned_bits);
      emit8(to_plain, row, kept & ~turned_bits);
    }
  }
  turned.set_size(to_turned.size);
  if (plain != nullptr) plain->set_size(to_plain.size);
  find_candidates_from(i, layout, order, search, turned, plain);
}

}  // namespace tw::routing::detail
