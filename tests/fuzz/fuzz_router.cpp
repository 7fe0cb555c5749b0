// libFuzzer target: layout validation and the router. Bytes become a layout
// (sizes and positions from small ranges so the VDS stays cheap to route);
// a layout validate() accepts must route without crashing, the whole table
// (route) must equal an oracle written from the definitions alone (each
// tile's sources by plain rectangle overlap, sorted by layer and rank; its
// displays by overlap, in layout order), and every rank's share
// (route_for) must agree with the table, and the router's candidate search
// must find the same at both its levels (scalar and AVX2, where the CPU has
// it). A disagreement traps, which libFuzzer reports with the input that
// caused it.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "candidates.hpp"
#include "fuzz_input.hpp"
#include "route_agreement.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/routing/router.hpp"

namespace {

using tw::fuzz::check;
using tw::fuzz::Reader;

// The oracle's overlap: both rectangles non-empty and sharing a pixel.
bool overlaps(const tw::routing::Rect& a, const tw::routing::Rect& b) {
  return a.w > 0 && a.h > 0 && b.w > 0 && b.h > 0 && a.x < b.x + b.w && b.x < a.x + a.w &&
         a.y < b.y + b.h && b.y < a.y + a.h;
}

// The routes from the definitions, independent of the router's keys and
// tile spans: true when `all` lists exactly them.
bool matches_oracle(const tw::routing::Layout& l, const tw::routing::Routes& all,
                    tw::routing::Order o) {
  using namespace tw::routing;
  const Rect vds{0, 0, l.vds_width, l.vds_height};
  for (std::int32_t t = 0; t < all.tiles; ++t) {
    const std::int32_t tx = t % l.tiles_x(), ty = t / l.tiles_x();
    const Rect tile{tx * l.tile_width, ty * l.tile_height,
                    std::min(l.tile_width, l.vds_width - tx * l.tile_width),
                    std::min(l.tile_height, l.vds_height - ty * l.tile_height)};
    std::vector<Source> in;
    for (const Source& s : l.sources) {
      // The part of the image on the VDS, then the tile.
      const std::int32_t x0 = std::max(s.rect.x, 0), y0 = std::max(s.rect.y, 0);
      const std::int32_t x1 = std::min(s.rect.x + s.rect.w, vds.w);
      const std::int32_t y1 = std::min(s.rect.y + s.rect.h, vds.h);
      if (overlaps(Rect{x0, y0, x1 - x0, y1 - y0}, tile)) in.push_back(s);
    }
    // Front to back: the larger layer first, equal layers the smaller rank.
    std::sort(in.begin(), in.end(), [o](const Source& a, const Source& b) {
      if (o != Order::by_rank && a.layer != b.layer) return a.layer > b.layer;
      return a.rank != b.rank ? a.rank < b.rank : a.image < b.image;
    });
    if (o == Order::back_to_front) std::reverse(in.begin(), in.end());
    const auto stages = all.stages(t);
    if (stages.size() != in.size()) return false;
    for (std::size_t i = 0; i < in.size(); ++i)
      if (stages[i] != in[i].rank || all.stage_image[all.stage_offset[t] + i] != in[i].image)
        return false;
    std::vector<std::int32_t> shown;
    for (const Display& d : l.displays)
      if (overlaps(d.rect, tile)) shown.push_back(d.rank);
    const auto ds = all.displays(t);
    if (!std::equal(ds.begin(), ds.end(), shown.begin(), shown.end())) return false;
  }
  return true;
}

// Both levels of the candidate search over every display's tiles and every
// source's, split at that source's key as route_for's own search is.
bool levels_agree(const tw::routing::Layout& l, tw::routing::Order o) {
  using namespace tw::routing;
  using namespace tw::routing::detail;
  if (!cpu_has_avx2()) return true;
  Candidates a, b, c, d;
  const auto same = [](const Candidates& x, const Candidates& y) {
    if (x.size() != y.size()) return false;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const Candidate& p = x.list()[i];
      const Candidate& q = y.list()[i];
      if (p.key != q.key || p.rank != q.rank || p.span.tx0 != q.span.tx0 ||
          p.span.ty0 != q.span.ty0 || p.span.tx1 != q.span.tx1 || p.span.ty1 != q.span.ty1)
        return false;
    }
    return true;
  };
  std::vector<CandidateSearch> searches;
  for (const Display& disp : l.displays)
    searches.push_back(CandidateSearch{l.tiles_of(disp.rect)});
  for (std::size_t i = 0; i < l.sources.size(); ++i)
    searches.push_back(CandidateSearch{l.tiles_of(l.sources[i].rect), i, key_of(l.sources[i], o)});
  for (const CandidateSearch& s : searches) {
    const bool two = s.skip != CandidateSearch::kNoSkip;
    find_candidates_scalar(l, o, s, a, two ? &b : nullptr);
    find_candidates_avx2(l, o, s, c, two ? &d : nullptr);
    if (!same(a, c) || (two && !same(b, d))) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tw::routing;
  Reader in{data, size};
  Layout l;
  l.vds_width = in.next(-2, 2048);
  l.vds_height = in.next(-2, 2048);
  l.tile_width = in.next(-2, 600);
  l.tile_height = in.next(-2, 600);
  const int ranks = in.next(1, 24);
  const int sources = in.next(0, 24);
  for (int i = 0; i < sources; ++i)
    l.sources.push_back(
        {in.next(-1, 25),
         {in.next(-3000, 3000), in.next(-3000, 3000), in.next(-2, 3000), in.next(-2, 3000)},
         in.next(-3, 3)});
  const int displays = in.next(0, 5);
  for (int i = 0; i < displays; ++i)
    l.displays.push_back(
        {in.next(-1, 25),
         {in.next(-10, 2048), in.next(-10, 2048), in.next(-2, 2048), in.next(-2, 2048)}});
  // Image indices last, so a short input (the seeds) has one image a rank.
  for (Source& s : l.sources)
    s.image = in.next(0, 3);
  try {
    l.validate(ranks);
  } catch (const tw::Error&) {
    return 0;  // refused with a message: fine
  }
  // Keep each input cheap: the grid must stay small.
  if (l.tile_count() > 4096) return 0;
  for (Order o : {Order::front_to_back, Order::back_to_front, Order::by_rank}) {
    const Routes all = route(l, o);
    check(all.tiles == l.tile_count());
    check(matches_oracle(l, all, o));
    check(levels_agree(l, o));
    LocalRoutes mine;
    for (int r = 0; r < ranks; ++r) {
      route_for(l, o, r, mine);
      check(tw::testing::share_disagreement(l, all, r, mine).empty());
    }
  }
  return 0;
}
