// The router's search for candidates: the sources that reach an area of
// tiles, each with its order key and its tile span clipped to the area. A
// rank's routing is a pass of this over every source for each of its images
// and displays, most of a whole-VDS display's routing, so the pass has an
// AVX2 form (candidate_search_avx2.cpp) beside the scalar one; both give the
// same list in the same order.
#pragma once

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "tilewire/routing/layout.hpp"
#include "tilewire/routing/router.hpp"

namespace tw::routing::detail {

// order_key's body, inlined into the passes over every source.
inline std::uint64_t key_of(const Source& s, Order o) noexcept {
  // Rank and image in the low 32 bits (the layout holds rank < 2^24, image
  // < 2^7); above them the layer, larger first: flipping the sign bit maps
  // int32 to uint32 in order, the complement puts larger first.
  const std::uint32_t who =
      (static_cast<std::uint32_t>(s.rank) << 8) | (static_cast<std::uint32_t>(s.image) & 0xFFU);
  if (o == Order::by_rank) return who;
  const std::uint32_t layer = ~(static_cast<std::uint32_t>(s.layer) ^ 0x8000'0000U);
  const std::uint64_t k = (std::uint64_t{layer} << 32) | who;
  return o == Order::front_to_back ? k : ~k;
}

// A source that overlaps the tiles a rank cares about (`area`), its key
// turned so that the one a tile takes first has the smallest. 32 bytes, the
// AVX2 pass writes it as one vector: key low and high word, rank, span.
struct alignas(32) Candidate {
  std::uint64_t key;
  std::int32_t rank;
  Layout::TileSpan span;  // clipped to the area
};
static_assert(sizeof(Candidate) == 32 && offsetof(Candidate, rank) == 8 &&
              offsetof(Candidate, span) == 12);

// The candidates of one search and their keys alone beside them (the
// selection's working copy: 8 bytes a candidate, not 32). Its storage only
// grows: a search writes into it by index, with no capacity check or
// reallocation a source.
class Candidates {
 public:
  // Before a search that may find up to `most`.
  void start(std::size_t most) {
    if (list_.size() < most) {
      list_.resize(most);
      keys_.resize(most);
    }
    size_ = 0;
  }
  // Field by field into the storage: a Candidate built aside and copied in
  // was stored in parts and reloaded whole, a store-forwarding stall on every
  // source of the pass (a tenth of a whole-VDS display's routing).
  void add(std::uint64_t key, std::int32_t rank, const Layout::TileSpan& span) noexcept {
    Candidate& c = list_[size_];
    c.key = key;
    c.rank = rank;
    c.span = span;
    keys_[size_++] = key;
  }
  std::span<Candidate> list() noexcept { return {list_.data(), size_}; }
  std::span<const Candidate> list() const noexcept { return {list_.data(), size_}; }
  std::span<std::uint64_t> keys() noexcept { return {keys_.data(), size_}; }

  // For a pass that writes every source's slot and keeps some: storage for
  // `start`'s `most`, and the count it kept.
  Candidate* storage() noexcept { return list_.data(); }
  std::uint64_t* key_storage() noexcept { return keys_.data(); }
  std::size_t size() const noexcept { return size_; }
  void set_size(std::size_t n) noexcept { size_ = n; }

 private:
  std::vector<Candidate> list_;
  std::vector<std::uint64_t> keys_;
  std::size_t size_ = 0;
};

// n / d for 0 <= n < 2^31 and 0 < d < 2^31 by a multiplication (an exact
// reciprocal: Granlund and Montgomery, 1994): with l = ceil(log2 d),
// m = floor(2^(32+l) / d) + 1 lies in (2^32, 2^33), and n / d is
// (n + (n * (m - 2^32) >> 32)) >> l, in 32 bits throughout (the vector
// pass's form).
class Divider {
 public:
  explicit Divider(std::int32_t d) noexcept
      : shift_(static_cast<int>(std::bit_width(static_cast<std::uint32_t>(d) - 1))),
        low_(static_cast<std::uint32_t>(
            ((std::uint64_t{1} << (32 + shift_)) / static_cast<std::uint64_t>(d)) + 1)) {}
  std::int32_t operator()(std::int32_t n) const noexcept {
    const auto u = static_cast<std::uint32_t>(n);
    const auto high = static_cast<std::uint32_t>((std::uint64_t{u} * low_) >> 32);
    return static_cast<std::int32_t>((u + high) >> shift_);
  }
  int shift() const noexcept { return shift_; }
  std::uint32_t low_multiplier() const noexcept { return low_; }

 private:
  int shift_;
  std::uint32_t low_;  // m - 2^32
};

// Layout::tiles_of with its divisions by the tile size done by Divider.
class SpanOf {
 public:
  explicit SpanOf(const Layout& l) noexcept : vds_(l.vds()), x_(l.tile_width), y_(l.tile_height) {}
  Layout::TileSpan operator()(const Rect& r) const noexcept {
    const Rect c = intersect(r, vds_);
    if (c.empty()) return Layout::TileSpan{};
    return Layout::TileSpan{x_(c.x), y_(c.y), x_(c.right() - 1) + 1, y_(c.bottom() - 1) + 1};
  }
  const Divider& x() const noexcept { return x_; }
  const Divider& y() const noexcept { return y_; }

 private:
  Rect vds_;
  Divider x_, y_;
};

inline Layout::TileSpan overlap(const Layout::TileSpan& a, const Layout::TileSpan& b) noexcept {
  return Layout::TileSpan{std::max(a.tx0, b.tx0), std::max(a.ty0, b.ty0), std::min(a.tx1, b.tx1),
                          std::min(a.ty1, b.ty1)};
}

// The pixels of a tile span, clipped to the VDS: a source that misses them
// overlaps none of its tiles (tested before any division).
inline Rect pixels_of(const Layout& l, const Layout::TileSpan& sp) noexcept {
  // In 64 bits: the last tile's far edge may pass 2^31 on a VDS near it.
  const auto edge = [](std::int32_t tile, std::int32_t size, std::int32_t vds) {
    return static_cast<std::int32_t>(std::min(std::int64_t{tile} * size, std::int64_t{vds}));
  };
  const std::int32_t x0 = edge(sp.tx0, l.tile_width, l.vds_width);
  const std::int32_t y0 = edge(sp.ty0, l.tile_height, l.vds_height);
  return Rect{x0, y0, edge(sp.tx1, l.tile_width, l.vds_width) - x0,
              edge(sp.ty1, l.tile_height, l.vds_height) - y0};
}

// What one search looks for: the sources whose tiles meet `area`, except
// the one at `skip` (the rank's own image). Keys below `split` go to the
// first list turned (~key: the largest first, an upstream's or a display
// tail's order), the others to the second list as they are; a search with
// no second list puts every source in the first, turned.
struct CandidateSearch {
  static constexpr std::size_t kNoSkip = ~std::size_t{0};
  Layout::TileSpan area;
  std::size_t skip = kNoSkip;
  std::uint64_t split = 0;
};

// The search, at the widest level the CPU has (compositor::best_kernel_level:
// TW_KERNEL_LEVEL=scalar makes it scalar too). `plain` may be null.
void find_candidates(const Layout& layout, Order order, const CandidateSearch& search,
                     Candidates& turned, Candidates* plain);
// Each level on its own, for the tests that hold them equal.
void find_candidates_scalar(const Layout& layout, Order order, const CandidateSearch& search,
                            Candidates& turned, Candidates* plain);
// Only where the CPU has AVX2 (cpu_has_avx2(), whatever TW_KERNEL_LEVEL says).
bool cpu_has_avx2() noexcept;
void find_candidates_avx2(const Layout& layout, Order order, const CandidateSearch& search,
                          Candidates& turned, Candidates* plain);
// The scalar search over sources [first, layout.sources.size()), appending
// to lists already started (the vector pass's tail).
void find_candidates_from(std::size_t first, const Layout& layout, Order order,
                          const CandidateSearch& search, Candidates& turned, Candidates* plain);

}  // namespace tw::routing::detail
