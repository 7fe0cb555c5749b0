// Router: both the whole table (counting sort by tile after one sort of the
// sources) and one rank's share (a neighbour search limited to its tiles).
#include "tilewire/pipeline/router.hpp"

#include <algorithm>
#include <limits>
#include <numeric>

namespace tw::pipeline {

std::uint64_t order_key(const Source& s, Order o) noexcept {
  // Front to back: larger layer first, then smaller rank.
  const auto layer = static_cast<std::uint32_t>(std::numeric_limits<std::int32_t>::max() - s.layer);
  const std::uint64_t k = (std::uint64_t{layer} << 32) | static_cast<std::uint32_t>(s.rank);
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
  std::vector<std::uint32_t> cursor(r.stage_offset.begin(), r.stage_offset.end() - 1);
  for (const std::uint32_t i : by_order) {
    const Layout::TileSpan& sp = spans[i];
    for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
      for (std::int32_t x = sp.tx0; x < sp.tx1; ++x)
        r.stage_rank[cursor[static_cast<std::size_t>(ty * tx + x)]++] = layout.sources[i].rank;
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
Layout::TileSpan overlap(const Layout::TileSpan& a, const Layout::TileSpan& b) noexcept {
  return Layout::TileSpan{std::max(a.tx0, b.tx0), std::max(a.ty0, b.ty0), std::min(a.tx1, b.tx1),
                          std::min(a.ty1, b.ty1)};
}
constexpr std::uint64_t kNone = std::numeric_limits<std::uint64_t>::max();
}  // namespace

void route_for(const Layout& layout, Order order, std::int32_t rank, LocalRoutes& out) {
  out.stages.clear();
  out.display_tiles.clear();
  const std::int32_t tx = layout.tiles_x();

  // Own stages: for each of my tiles, the nearest source before me
  // (upstream), the nearest after me (downstream) and how many come before.
  const Source* me = nullptr;
  for (const Source& s : layout.sources)
    if (s.rank == rank) me = &s;
  if (me != nullptr) {
    const Layout::TileSpan mine = layout.tiles_of(me->rect);
    const std::uint64_t my_key = order_key(*me, order);
    const std::int32_t mw = mine.tx1 - mine.tx0;
    struct Near {
      std::uint64_t up_key = 0, down_key = kNone;
      std::int32_t up = -1, down = -1, before = 0;
    };
    thread_local std::vector<Near> near;
    near.assign(mine.empty() ? 0 : static_cast<std::size_t>(mw * (mine.ty1 - mine.ty0)), Near{});
    for (const Source& s : layout.sources) {
      if (&s == me) continue;
      const Layout::TileSpan o = overlap(layout.tiles_of(s.rect), mine);
      if (o.empty()) continue;
      const std::uint64_t k = order_key(s, order);
      for (std::int32_t ty = o.ty0; ty < o.ty1; ++ty) {
        Near* row = near.data() + static_cast<std::size_t>((ty - mine.ty0) * mw);
        for (std::int32_t x = o.tx0; x < o.tx1; ++x) {
          Near& n = row[x - mine.tx0];
          if (k < my_key) {
            ++n.before;
            if (n.up < 0 || k > n.up_key) n.up_key = k, n.up = s.rank;
          } else if (k < n.down_key) {
            n.down_key = k, n.down = s.rank;
          }
        }
      }
    }
    for (std::int32_t ty = mine.ty0; ty < mine.ty1; ++ty)
      for (std::int32_t x = mine.tx0; x < mine.tx1; ++x) {
        const Near& n = near[static_cast<std::size_t>((ty - mine.ty0) * mw + (x - mine.tx0))];
        out.stages.push_back(StageRoute{ty * tx + x, n.before, n.up, n.down});
      }
  }

  // Displayed tiles: the last source of each tile sends it.
  for (std::size_t d = 0; d < layout.displays.size(); ++d) {
    if (layout.displays[d].rank != rank) continue;
    const Layout::TileSpan shown = layout.tiles_of(layout.displays[d].rect);
    const std::int32_t sw = shown.tx1 - shown.tx0;
    struct Tail {
      std::uint64_t key = 0;
      std::int32_t rank = -1;
    };
    thread_local std::vector<Tail> tail;
    tail.assign(static_cast<std::size_t>(sw * (shown.ty1 - shown.ty0)), Tail{});
    for (const Source& s : layout.sources) {
      const Layout::TileSpan o = overlap(layout.tiles_of(s.rect), shown);
      if (o.empty()) continue;
      const std::uint64_t k = order_key(s, order);
      for (std::int32_t ty = o.ty0; ty < o.ty1; ++ty) {
        Tail* row = tail.data() + static_cast<std::size_t>((ty - shown.ty0) * sw);
        for (std::int32_t x = o.tx0; x < o.tx1; ++x) {
          Tail& t = row[x - shown.tx0];
          if (t.rank < 0 || k > t.key) t.key = k, t.rank = s.rank;
        }
      }
    }
    for (std::int32_t ty = shown.ty0; ty < shown.ty1; ++ty)
      for (std::int32_t x = shown.tx0; x < shown.tx1; ++x) {
        const Tail& t = tail[static_cast<std::size_t>((ty - shown.ty0) * sw + (x - shown.tx0))];
        if (t.rank >= 0)
          out.display_tiles.push_back(DisplayTile{ty * tx + x, static_cast<std::int32_t>(d), t.rank});
      }
  }
}

}  // namespace tw::pipeline
