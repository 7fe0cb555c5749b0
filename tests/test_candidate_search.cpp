// The router's candidate search at both levels: the AVX2 pass must find the
// same candidates as the scalar one, in the same order, with the same keys
// and spans, on layouts built to reach the vector pass's edges (tile sizes of
// every shape, coordinates off the VDS and near 2^31, sizes 0, every order,
// splits at and around a source's key, fewer sources than a vector step).
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include "candidates.hpp"

namespace {

using namespace tw::routing;
using namespace tw::routing::detail;

std::string describe(const Candidates& c) {
  std::ostringstream o;
  for (const Candidate& x : c.list())
    o << std::hex << x.key << std::dec << " r" << x.rank << " [" << x.span.tx0 << "," << x.span.ty0
      << "," << x.span.tx1 << "," << x.span.ty1 << ")\n";
  return o.str();
}

std::string describe(const Layout& l, const CandidateSearch& s) {
  std::ostringstream o;
  o << "VDS " << l.vds_width << "x" << l.vds_height << ", tiles " << l.tile_width << "x"
    << l.tile_height << ", area [" << s.area.tx0 << "," << s.area.ty0 << "," << s.area.tx1 << ","
    << s.area.ty1 << "), skip " << static_cast<std::int64_t>(s.skip) << ", split " << std::hex
    << s.split << std::dec << "; sources:\n";
  for (const Source& x : l.sources)
    o << "  rank " << x.rank << " image " << x.image << " layer " << x.layer << " rect " << x.rect.x
      << "," << x.rect.y << " " << x.rect.w << "x" << x.rect.h << "\n";
  return o.str();
}

struct Grid {
  std::int32_t vds_w, vds_h, tile_w, tile_h;
};

Layout random_layout(const Grid& g, int sources, std::mt19937& rng) {
  Layout l;
  l.vds_width = g.vds_w;
  l.vds_height = g.vds_h;
  l.tile_width = g.tile_w;
  l.tile_height = g.tile_h;
  constexpr std::int64_t kMax = std::numeric_limits<std::int32_t>::max();
  const auto pick = [&](std::int64_t lo, std::int64_t hi) {  // [lo, hi]
    return static_cast<std::int32_t>(
        lo + static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(hi - lo + 1)));
  };
  for (int i = 0; i < sources; ++i) {
    Source s;
    s.rank = pick(0, kMaxRanks - 1);
    s.image = pick(0, kMaxImagesPerRank - 1);
    const auto extent = [&](std::int32_t vds, std::int32_t tile) {
      // A start before, on or after the VDS, often on a tile edge; a size
      // that keeps x + w in 32 bits, sometimes 0.
      std::int64_t x = 0;
      switch (rng() % 4) {
        case 0:
          x = pick(-std::int64_t{vds}, vds);
          break;
        case 1:
          x = std::int64_t{pick(0, (vds - 1) / tile)} * tile + pick(-2, 2);
          break;
        case 2:
          x = vds - pick(0, 3);
          break;
        default:
          x = pick(-kMax, kMax);
          break;
      }
      x = std::clamp(x, -kMax, kMax);
      const std::int64_t room = kMax - x;
      const std::int64_t w =
          rng() % 8 == 0 ? 0 : pick(0, std::min({room, 2 * std::int64_t{vds}, kMax}));
      return std::pair{static_cast<std::int32_t>(x), static_cast<std::int32_t>(w)};
    };
    std::tie(s.rect.x, s.rect.w) = extent(g.vds_w, g.tile_w);
    std::tie(s.rect.y, s.rect.h) = extent(g.vds_h, g.tile_h);
    switch (rng() % 3) {
      case 0:
        s.layer = pick(-3, 3);
        break;
      case 1:
        s.layer = rng() % 2 == 0 ? std::numeric_limits<std::int32_t>::min()
                                 : std::numeric_limits<std::int32_t>::max();
        break;
      default:
        s.layer = static_cast<std::int32_t>(rng());
        break;
    }
    l.sources.push_back(s);
  }
  return l;
}

TEST(CandidateSearch, TheAvx2PassFindsWhatTheScalarOneFinds) {
  if (!cpu_has_avx2()) GTEST_SKIP() << "this CPU has no AVX2";
  constexpr std::int32_t kMax = std::numeric_limits<std::int32_t>::max();
  const Grid grids[] = {{8192, 6144, 256, 256},
                        {64, 48, 1, 1},
                        {1000, 777, 3, 7},
                        {4096, 4096, 255, 257},
                        {kMax, kMax, (1 << 30) + 1, (1 << 27) - 1},
                        {kMax, 4097, kMax / 3, 4097},
                        {kMax - 1, kMax, 46341, 1 << 30}};
  std::mt19937 rng(71);
  Candidates scalar_turned, scalar_plain, vector_turned, vector_plain;
  int searches = 0, found = 0;
  for (const Grid& g : grids) {
    for (const int sources : {0, 1, 8, 9, 17, 64, 301}) {
      const Layout l = random_layout(g, sources, rng);
      const std::int32_t tx = l.tiles_x(), ty = l.tiles_y();
      for (int trial = 0; trial < 12; ++trial) {
        CandidateSearch search;
        // The whole grid, one tile, a random part of it, a corner.
        const auto at = [&](std::int32_t n) {
          return static_cast<std::int32_t>(rng() % static_cast<std::uint32_t>(n));
        };
        switch (trial % 4) {
          case 0:
            search.area = {0, 0, tx, ty};
            break;
          case 1: {
            const std::int32_t x = at(tx), y = at(ty);
            search.area = {x, y, x + 1, y + 1};
            break;
          }
          case 2: {
            const std::int32_t x0 = at(tx), y0 = at(ty);
            search.area = {x0, y0, x0 + 1 + at(tx - x0), y0 + 1 + at(ty - y0)};
            break;
          }
          default:
            search.area = {tx - 1, ty - 1, tx, ty};
            break;
        }
        if (sources > 0 && rng() % 2 == 0)
          search.skip = rng() % static_cast<std::uint32_t>(sources);
        for (Order o : {Order::front_to_back, Order::back_to_front, Order::by_rank}) {
          // A split at a source's key (as route_for's own search has), one
          // either side of it, and the extremes.
          std::uint64_t split = 0;
          if (sources > 0)
            split = key_of(l.sources[rng() % static_cast<std::uint32_t>(sources)], o);
          for (const std::uint64_t s :
               {split, split + 1, split - 1, std::uint64_t{0}, ~std::uint64_t{0}}) {
            search.split = s;
            for (const bool two : {false, true}) {
              find_candidates_scalar(l, o, search, scalar_turned, two ? &scalar_plain : nullptr);
              find_candidates_avx2(l, o, search, vector_turned, two ? &vector_plain : nullptr);
              ASSERT_EQ(describe(vector_turned), describe(scalar_turned))
                  << "turned list: " << describe(l, search);
              if (two) {
                ASSERT_EQ(describe(vector_plain), describe(scalar_plain))
                    << "plain list: " << describe(l, search);
              }
              // The keys beside the list are the list's keys.
              for (std::size_t i = 0; i < vector_turned.size(); ++i)
                ASSERT_EQ(vector_turned.keys()[i], vector_turned.list()[i].key);
              ++searches;
              found += static_cast<int>(scalar_turned.size());
            }
          }
        }
      }
    }
  }
  // The layouts did reach the pass's work, not only its early outs.
  EXPECT_GT(found, searches);
}

}  // namespace
