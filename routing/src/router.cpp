// Router: both the whole table (counting sort by tile after one sort of the
// sources) and one rank's share (a neighbour search limited to its tiles).
#include "tilewire/routing/router.hpp"

#include <algorithm>
#include <limits>
#include <numeric>

namespace tw::routing {

std::uint64_t order_key(const Source& s, Order o) noexcept {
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

Routes route(const Layout& layout, Order order) {
  Routes r;
  r.tiles = layout.tile_count();
  const auto tiles = static_cast<std::size_t>(r.tiles);
  const std::int32_t tx = layout.tiles_x();

  std::vector<std::uint32_t> by_order(layout.sources.size());
  std::iota(by_order.begin(), by_order.end(), 0U);
  std::sort(by_order.begin(), by_order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return order_key(layout.sources[a], order) < order_key(layout.sources[b], order);
  });

  r.stage_offset.assign(tiles + 1, 0);
  std::vector<Layout::TileSpan> spans(layout.sources.size());
  for (std::size_t i = 0; i < layout.sources.size(); ++i) {
    spans[i] = layout.tiles_of(layout.sources[i].rect);
    for (std::int32_t ty = spans[i].ty0; ty < spans[i].ty1; ++ty)
      for (std::int32_t x = spans[i].tx0; x < spans[i].tx1; ++x)
        ++r.stage_offset[static_cast<std::size_t>(ty * tx + x) + 1];
  }
  std::partial_sum(r.stage_offset.begin(), r.stage_offset.end(), r.stage_offset.begin());
  r.stage_rank.resize(r.stage_offset.back());
  r.stage_image.resize(r.stage_offset.back());
  std::vector<std::uint32_t> cursor(r.stage_offset.begin(), r.stage_offset.end() - 1);
  for (const std::uint32_t i : by_order) {
    const Layout::TileSpan& sp = spans[i];
    for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
      for (std::int32_t x = sp.tx0; x < sp.tx1; ++x) {
        const std::uint32_t at = cursor[static_cast<std::size_t>(ty * tx + x)]++;
        r.stage_rank[at] = layout.sources[i].rank;
        r.stage_image[at] = layout.sources[i].image;
      }
  }

  r.display_offset.assign(tiles + 1, 0);
  for (const Display& d : layout.displays) {
    const Layout::TileSpan sp = layout.tiles_of(d.rect);
    for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
      for (std::int32_t x = sp.tx0; x < sp.tx1; ++x)
        ++r.display_offset[static_cast<std::size_t>(ty * tx + x) + 1];
  }
  std::partial_sum(r.display_offset.begin(), r.display_offset.end(), r.display_offset.begin());
  r.display_rank.resize(r.display_offset.back());
  cursor.assign(r.display_offset.begin(), r.display_offset.end() - 1);
  for (const Display& d : layout.displays) {  // displays in layout order
    const Layout::TileSpan sp = layout.tiles_of(d.rect);
    for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
      for (std::int32_t x = sp.tx0; x < sp.tx1; ++x)
        r.display_rank[cursor[static_cast<std::size_t>(ty * tx + x)]++] = d.rank;
  }
  return r;
}

namespace {

inline Layout::TileSpan overlap(const Layout::TileSpan& a, const Layout::TileSpan& b) noexcept {
  return Layout::TileSpan{std::max(a.tx0, b.tx0), std::max(a.ty0, b.ty0), std::min(a.tx1, b.tx1),
                          std::min(a.ty1, b.ty1)};
}

// A source that overlaps the tiles a rank cares about (`area`).
struct Candidate {
  std::uint64_t key;
  std::int32_t rank;
  Layout::TileSpan span;  // clipped to the area
};

// Tile counts over `area` from rectangle increments (a 2-D difference array):
// O(candidates + tiles), however large the rectangles. count[y * (w + 1) + x]
// is tile (x, y)'s; returns how many tiles have at least one candidate.
std::size_t coverage(const std::vector<Candidate>& cands, const Layout::TileSpan& area,
                     std::vector<std::int32_t>& count) {
  const std::int32_t w = area.tx1 - area.tx0, h = area.ty1 - area.ty0;
  count.assign(static_cast<std::size_t>((w + 1) * (h + 1)), 0);
  const auto at = [&](std::int32_t x, std::int32_t y) -> std::int32_t& {
    return count[static_cast<std::size_t>((y - area.ty0) * (w + 1) + (x - area.tx0))];
  };
  for (const Candidate& c : cands) {
    ++at(c.span.tx0, c.span.ty0);
    --at(c.span.tx1, c.span.ty0);
    --at(c.span.tx0, c.span.ty1);
    ++at(c.span.tx1, c.span.ty1);
  }
  for (std::int32_t y = 0; y <= h; ++y)
    for (std::int32_t x = 0; x <= w; ++x) {
      std::int32_t& v = count[static_cast<std::size_t>(y * (w + 1) + x)];
      if (x > 0) v += count[static_cast<std::size_t>(y * (w + 1) + x - 1)];
      if (y > 0) v += count[static_cast<std::size_t>((y - 1) * (w + 1) + x)];
      if (x > 0 && y > 0) v -= count[static_cast<std::size_t>((y - 1) * (w + 1) + x - 1)];
    }
  std::size_t covered = 0;
  for (std::int32_t y = 0; y < h; ++y)
    for (std::int32_t x = 0; x < w; ++x)
      covered += count[static_cast<std::size_t>(y * (w + 1) + x)] > 0;
  return covered;
}

// For every tile of `area`, the rank of the covering candidate with the
// largest key (`largest`) or the smallest. Candidates are visited in that key
// order in growing batches (a selection, not a full sort) and each tile is
// settled by the first candidate that covers it; with heavy overlap almost
// every tile is settled after a few dozen sources. The few left (edge tiles
// that few sources reach) are then settled in one pass over the remaining
// candidates, each that reaches one looking only at the unsettled tiles of
// its own rows.
void extreme_cover(std::vector<Candidate>& cands, const Layout::TileSpan& area, bool largest,
                   std::size_t covered, std::vector<std::int32_t>& out) {
  const std::int32_t w = area.tx1 - area.tx0, h = area.ty1 - area.ty0;
  out.assign(static_cast<std::size_t>(w * h), -1);
  const auto first = [largest](const Candidate& a, const Candidate& b) {
    return largest ? a.key > b.key : a.key < b.key;
  };
  constexpr std::size_t kFewLeft = 48;  // below this, one final pass beats more batches
  std::size_t settled = 0, begin = 0, batch = 32;
  while (settled < covered && begin < cands.size() &&
         (begin == 0 || covered - settled > kFewLeft)) {
    const std::size_t end = std::min(cands.size(), begin + batch);
    const auto b = cands.begin() + static_cast<std::ptrdiff_t>(begin);
    const auto e = cands.begin() + static_cast<std::ptrdiff_t>(end);
    if (end < cands.size()) std::nth_element(b, e, cands.end(), first);
    std::sort(b, e, first);
    for (auto c = b; c != e && settled < covered; ++c)
      for (std::int32_t y = c->span.ty0; y < c->span.ty1; ++y) {
        std::int32_t* row = out.data() + static_cast<std::size_t>((y - area.ty0) * w);
        for (std::int32_t x = c->span.tx0; x < c->span.tx1; ++x)
          if (row[x - area.tx0] < 0) row[x - area.tx0] = c->rank, ++settled;
      }
    begin = end;
    batch *= 2;
  }
  if (settled == covered || begin >= cands.size()) return;

  // Final pass: the unsettled tiles by row, with the best key seen so far.
  thread_local std::vector<std::uint32_t> row_begin;
  thread_local std::vector<std::int32_t> cols;
  thread_local std::vector<std::uint64_t> best;
  row_begin.assign(static_cast<std::size_t>(h) + 1, 0);
  cols.clear();
  for (std::int32_t y = 0; y < h; ++y) {
    for (std::int32_t x = 0; x < w; ++x)
      if (out[static_cast<std::size_t>(y * w + x)] < 0) cols.push_back(x + area.tx0);
    row_begin[static_cast<std::size_t>(y) + 1] = static_cast<std::uint32_t>(cols.size());
  }
  best.assign(cols.size(), largest ? 0 : ~std::uint64_t{0});
  thread_local std::vector<std::int32_t> best_rank;
  best_rank.assign(cols.size(), -1);
  // Unsettled tiles counted over any rectangle in O(1) (a 2-D prefix sum):
  // most candidates left reach none of them (the few are at the edges) and
  // are passed over without a look at their rows.
  thread_local std::vector<std::int32_t> left;
  const auto stride = static_cast<std::size_t>(w) + 1;
  left.assign(stride * (static_cast<std::size_t>(h) + 1), 0);
  const auto at = [stride](std::int32_t x, std::int32_t y) {
    return static_cast<std::size_t>(y) * stride + static_cast<std::size_t>(x);
  };
  for (std::int32_t y = 0; y < h; ++y)
    for (std::int32_t x = 0; x < w; ++x)
      left[at(x + 1, y + 1)] = left[at(x, y + 1)] + left[at(x + 1, y)] - left[at(x, y)] +
                               (out[static_cast<std::size_t>(y * w + x)] < 0);
  for (std::size_t i = begin; i < cands.size(); ++i) {
    const Candidate& c = cands[i];
    const std::int32_t x0 = c.span.tx0 - area.tx0, x1 = c.span.tx1 - area.tx0;
    const std::int32_t y0 = c.span.ty0 - area.ty0, y1 = c.span.ty1 - area.ty0;
    if (left[at(x1, y1)] - left[at(x0, y1)] - left[at(x1, y0)] + left[at(x0, y0)] == 0) continue;
    for (std::int32_t y = c.span.ty0; y < c.span.ty1; ++y) {
      const auto r = static_cast<std::size_t>(y - area.ty0);
      for (std::uint32_t j = row_begin[r]; j < row_begin[r + 1]; ++j) {
        if (cols[j] < c.span.tx0 || cols[j] >= c.span.tx1) continue;
        if (best_rank[j] < 0 || (largest ? c.key > best[j] : c.key < best[j]))
          best[j] = c.key, best_rank[j] = c.rank;
      }
    }
  }
  for (std::int32_t y = 0; y < h; ++y)
    for (std::uint32_t j = row_begin[static_cast<std::size_t>(y)];
         j < row_begin[static_cast<std::size_t>(y) + 1]; ++j)
      out[static_cast<std::size_t>(y * w + cols[j] - area.tx0)] = best_rank[j];
}

// The pixels of a tile span, clipped to the VDS: a source that misses them
// overlaps none of its tiles (tested before any division).
Rect pixels_of(const Layout& l, const Layout::TileSpan& sp) noexcept {
  return intersect(Rect{sp.tx0 * l.tile_width, sp.ty0 * l.tile_height,
                        (sp.tx1 - sp.tx0) * l.tile_width, (sp.ty1 - sp.ty0) * l.tile_height},
                   l.vds());
}

inline bool touches(const Rect& a, const Rect& b) noexcept {
  return a.x < b.right() && b.x < a.right() && a.y < b.bottom() && b.y < a.bottom() && !a.empty() &&
         !b.empty();
}

}  // namespace

void route_for(const Layout& layout, Order order, std::int32_t rank, LocalRoutes& out) {
  out.stages.clear();
  out.stage_images.clear();
  out.display_tiles.clear();
  const std::int32_t tx = layout.tiles_x();
  thread_local std::vector<Candidate> before, after;
  thread_local std::vector<std::int32_t> count_before, count_after, up, down;

  // Own stages: for each of my images, in each of its tiles, upstream is the
  // covering source just before it (largest key below its own), downstream
  // the one just after (either may be another image of mine).
  struct Entry {
    std::uint64_t key;
    StageRoute route;  // image_begin holds the image index until the merge
  };
  thread_local std::vector<Entry> own;
  own.clear();
  int own_sources = 0;
  for (const Source& me : layout.sources) {
    if (me.rank != rank) continue;
    const Layout::TileSpan mine = layout.tiles_of(me.rect);
    if (mine.empty()) continue;
    ++own_sources;
    const std::uint64_t my_key = order_key(me, order);
    before.clear();
    after.clear();
    const Rect area = pixels_of(layout, mine);
    for (const Source& s : layout.sources) {
      if (&s == &me || !touches(s.rect, area)) continue;
      const Layout::TileSpan o = overlap(layout.tiles_of(s.rect), mine);
      if (o.empty()) continue;
      const std::uint64_t k = order_key(s, order);
      (k < my_key ? before : after).push_back(Candidate{k, s.rank, o});
    }
    extreme_cover(before, mine, true, coverage(before, mine, count_before), up);
    extreme_cover(after, mine, false, coverage(after, mine, count_after), down);
    const std::int32_t w = mine.tx1 - mine.tx0, h = mine.ty1 - mine.ty0;
    for (std::int32_t y = 0; y < h; ++y)
      for (std::int32_t x = 0; x < w; ++x) {
        const auto i = static_cast<std::size_t>(y * w + x);
        const auto c = static_cast<std::size_t>(y * (w + 1) + x);
        own.push_back(Entry{my_key, StageRoute{(mine.ty0 + y) * tx + mine.tx0 + x, count_before[c],
                                               up[i], down[i], count_before[c] + 1 + count_after[c],
                                               static_cast<std::uint32_t>(me.image), 1}});
      }
  }
  // By tile, then chain order (one image's entries already are); an image
  // whose upstream is mine follows my previous one directly: one stage.
  if (own_sources > 1)
    std::sort(own.begin(), own.end(), [](const Entry& a, const Entry& b) {
      return a.route.tile != b.route.tile ? a.route.tile < b.route.tile : a.key < b.key;
    });
  for (const Entry& e : own) {
    const auto image = static_cast<std::int32_t>(e.route.image_begin);
    if (!out.stages.empty() && out.stages.back().tile == e.route.tile && e.route.upstream == rank) {
      StageRoute& merged = out.stages.back();
      merged.downstream = e.route.downstream;
      ++merged.images;
    } else {
      out.stages.push_back(e.route);
      out.stages.back().image_begin = static_cast<std::uint32_t>(out.stage_images.size());
    }
    out.stage_images.push_back(image);
  }

  // Displayed tiles: the last source of each tile sends it.
  for (std::size_t d = 0; d < layout.displays.size(); ++d) {
    if (layout.displays[d].rank != rank) continue;
    const Layout::TileSpan shown = layout.tiles_of(layout.displays[d].rect);
    after.clear();
    const Rect area = pixels_of(layout, shown);
    for (const Source& s : layout.sources) {
      if (!touches(s.rect, area)) continue;
      const Layout::TileSpan o = overlap(layout.tiles_of(s.rect), shown);
      if (!o.empty()) after.push_back(Candidate{order_key(s, order), s.rank, o});
    }
    extreme_cover(after, shown, true, coverage(after, shown, count_after), down);
    const std::int32_t w = shown.tx1 - shown.tx0, h = shown.ty1 - shown.ty0;
    for (std::int32_t y = 0; y < h; ++y)
      for (std::int32_t x = 0; x < w; ++x)
        if (const std::int32_t tail = down[static_cast<std::size_t>(y * w + x)]; tail >= 0)
          out.display_tiles.push_back(DisplayTile{(shown.ty0 + y) * tx + shown.tx0 + x,
                                                  static_cast<std::int32_t>(d), tail});
  }
}

}  // namespace tw::routing
