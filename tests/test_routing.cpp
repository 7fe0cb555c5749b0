// The routing layer alone (no transport): layout validation, and the router's
// order, ties and drops, and one rank's share against the whole table.
#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <string>

#include "random_layout.hpp"
#include "route_agreement.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/routing/layout.hpp"
#include "tilewire/routing/router.hpp"
#include "tilewire/routing/routing_record.hpp"

namespace tw::routing {
namespace {

using compositor::Operator;
using compositor::PixelFormat;
using testing::random_layout;

// ---- layout ----------------------------------------------------------------

Layout small_layout() {
  Layout l;
  l.vds_width = 1000;
  l.vds_height = 600;
  l.tile_width = 256;
  l.tile_height = 128;
  l.sources = {{0, {0, 0, 300, 300}, 1}, {1, {-50, 500, 400, 400}, 2}};
  l.displays = {{0, {0, 0, 1000, 600}}};
  return l;
}

void expect_invalid(const Layout& l, const std::string& needle, int ranks = 0) {
  try {
    l.validate(ranks);
    ADD_FAILURE() << "accepted a layout that should fail with: " << needle;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Layout, ValidLayoutPassesAndSourcesOffTheVdsAreClipped) {
  Layout l = small_layout();
  l.sources.push_back({2, {5000, 5000, 10, 10}, 0});  // wholly off: fine, overlaps nothing
  EXPECT_NO_THROW(l.validate(3));
  EXPECT_EQ(l.tiles_x(), 4);  // 1000 / 256: the last column is 232 wide
  EXPECT_EQ(l.tiles_y(), 5);
  EXPECT_EQ(l.tile_rect(3), (Rect{768, 0, 232, 128}));
  EXPECT_EQ(l.tile_rect(19), (Rect{768, 512, 232, 88}));
  const auto sp = l.tiles_of(l.sources[1].rect);  // clipped to x 0..350, y 500..600
  EXPECT_EQ(sp.tx0, 0);
  EXPECT_EQ(sp.tx1, 2);
  EXPECT_EQ(sp.ty0, 3);
  EXPECT_EQ(sp.ty1, 5);
  EXPECT_TRUE(l.tiles_of(l.sources[2].rect).empty());
}

TEST(Layout, MalformedLayoutsAreRefusedNamingTheProblem) {
  Layout l = small_layout();
  l.vds_width = 0;
  expect_invalid(l, "VDS size 0x600 must be positive");
  l = small_layout();
  l.tile_height = -4;
  expect_invalid(l, "tile size 256x-4 must be positive");
  l = small_layout();
  l.tile_width = 2000;
  expect_invalid(l, "larger than the VDS");
  l = small_layout();
  l.vds_width = 1 << 20, l.vds_height = 1 << 20, l.tile_width = 1, l.tile_height = 1;
  expect_invalid(l, "tiles, more than");
  l = small_layout();
  l.displays[0].rect = {900, 0, 200, 100};
  expect_invalid(l, "display 0 (rank 0): rectangle 200x100+900+0 is not inside the VDS");
  l = small_layout();
  l.displays[0].rect.w = 0;
  expect_invalid(l, "has no pixels");
  l = small_layout();
  l.sources[1].rank = 0;
  expect_invalid(l, "rank 0 has two sources");
  l = small_layout();
  l.displays.push_back({0, {0, 0, 10, 10}});
  expect_invalid(l, "rank 0 has two displays");
  l = small_layout();
  l.sources[1].rect.w = -1;
  expect_invalid(l, "negative size");
  l = small_layout();
  expect_invalid(l, "rank outside 0..0", 1);
  l = small_layout();
  l.sources[1].image = kMaxImagesPerRank;
  expect_invalid(l, "image index outside 0..127");
  l = small_layout();
  l.sources[1].rank = 0;
  l.sources[1].image = 1;  // a second image of rank 0 is fine
  l.validate();
  l.sources.push_back({0, {0, 0, 5, 5}, 0, 1});
  expect_invalid(l, "rank 0 has two sources with image index 1");
}

// ---- router ----------------------------------------------------------------

TEST(Router, OrdersByLayerThenRankAndReversesForOver) {
  Layout l;
  l.vds_width = l.vds_height = 256;
  l.tile_width = l.tile_height = 256;
  // Layers: rank 3 on top, ranks 0 and 2 tie below it, rank 1 at the bottom.
  l.sources = {{0, {0, 0, 10, 10}, 5},
               {1, {0, 0, 10, 10}, 1},
               {2, {0, 0, 10, 10}, 5},
               {3, {0, 0, 10, 10}, 9}};
  l.displays = {{1, {0, 0, 256, 256}}};
  const Routes f2b = route(l, Order::front_to_back);
  const std::vector<std::int32_t> want{3, 0, 2, 1};
  EXPECT_EQ(std::vector<std::int32_t>(f2b.stages(0).begin(), f2b.stages(0).end()), want);
  const Routes b2f = route(l, Order::back_to_front);
  const std::vector<std::int32_t> rev{1, 2, 0, 3};
  EXPECT_EQ(std::vector<std::int32_t>(b2f.stages(0).begin(), b2f.stages(0).end()), rev);
  // A commutative operator's chain: rank order, whatever the layers.
  const Routes by_rank = route(l, Order::by_rank);
  const std::vector<std::int32_t> ranks{0, 1, 2, 3};
  EXPECT_EQ(std::vector<std::int32_t>(by_rank.stages(0).begin(), by_rank.stages(0).end()), ranks);
  EXPECT_EQ(f2b.displays(0).size(), 1U);
  LocalRoutes mine;
  route_for(l, Order::front_to_back, 0, mine);
  ASSERT_EQ(mine.stages.size(), 1U);
  EXPECT_EQ(mine.stages[0].upstream, 3);
  EXPECT_EQ(mine.stages[0].downstream, 2);
  EXPECT_EQ(mine.stages[0].position, 1);
  route_for(l, Order::front_to_back, 1, mine);
  ASSERT_EQ(mine.display_tiles.size(), 1U);
  EXPECT_EQ(mine.display_tiles[0].tail, 1);  // rank 1 is last and shows the tile itself
  EXPECT_EQ(mine.stages[0].downstream, -1);
}

TEST(Router, ARanksImagesInARowAreOneStageAndApartAreTwo) {
  Layout l;
  l.vds_width = l.vds_height = 256;
  l.tile_width = l.tile_height = 256;
  // Front to back: rank 0 image 1 (layer 9), rank 0 image 0 (layer 8), rank 1
  // (layer 5), rank 0 image 2 (layer 2).
  l.sources = {{0, {0, 0, 10, 10}, 8, 0},
               {1, {0, 0, 10, 10}, 5, 0},
               {0, {0, 0, 10, 10}, 2, 2},
               {0, {0, 0, 10, 10}, 9, 1}};
  l.displays = {{1, {0, 0, 256, 256}}};
  l.validate(2);
  const Routes all = route(l, Order::front_to_back);
  EXPECT_EQ(std::vector<std::int32_t>(all.stages(0).begin(), all.stages(0).end()),
            (std::vector<std::int32_t>{0, 0, 1, 0}));
  EXPECT_EQ(all.stage_image, (std::vector<std::int32_t>{1, 0, 0, 2}));
  LocalRoutes mine;
  route_for(l, Order::front_to_back, 0, mine);
  ASSERT_EQ(mine.stages.size(), 2U);
  const StageRoute& head = mine.stages[0];
  EXPECT_EQ(head.position, 0);
  EXPECT_EQ(head.upstream, -1);
  EXPECT_EQ(head.downstream, 1);
  EXPECT_EQ(head.images, 2);
  EXPECT_EQ(head.layers, 4);
  EXPECT_EQ(mine.stage_images[head.image_begin], 1);
  EXPECT_EQ(mine.stage_images[head.image_begin + 1], 0);
  const StageRoute& last = mine.stages[1];
  EXPECT_EQ(last.position, 3);
  EXPECT_EQ(last.upstream, 1);
  EXPECT_EQ(last.downstream, -1);
  EXPECT_EQ(last.images, 1);
  EXPECT_EQ(mine.stage_images[last.image_begin], 2);
  EXPECT_EQ(tw::testing::share_disagreement(l, all, 0, mine), "");
  route_for(l, Order::front_to_back, 1, mine);
  ASSERT_EQ(mine.stages.size(), 1U);
  EXPECT_EQ(mine.stages[0].position, 2);
  EXPECT_EQ(mine.stages[0].upstream, 0);
  EXPECT_EQ(mine.stages[0].downstream, 0);
  ASSERT_EQ(mine.display_tiles.size(), 1U);
  EXPECT_EQ(mine.display_tiles[0].tail, 0);
}

TEST(Router, EachRanksShareAgreesWithTheWholeTable) {
  std::mt19937 rng(7);
  for (int iter = 0; iter < 300; ++iter) {
    const int ranks = 1 + static_cast<int>(rng() % 16);
    const int displays = 1 + static_cast<int>(rng() % std::min(4, ranks));
    // Every third layout: ranks with several images (several blocks each).
    const Layout l = random_layout(rng, ranks, displays, iter % 3 == 0 ? 4 : 1);
    l.validate(ranks);
    for (Order o : {Order::front_to_back, Order::back_to_front, Order::by_rank}) {
      const Routes all = route(l, o);
      LocalRoutes mine;
      for (int r = 0; r < ranks; ++r) {
        route_for(l, o, r, mine);
        EXPECT_EQ(tw::testing::share_disagreement(l, all, r, mine), "") << "rank " << r;
      }
    }
  }
}

// The router benchmark's shape, smaller: many large sources over a large
// VDS, one rank showing all of it and a 4x4 wall on sixteen others. The
// display's share settles most tiles in a few batches and the edge tiles in
// its final pass: every share must still agree with the whole table.
TEST(Router, SharesAgreeWithManySourcesAndAWholeVdsDisplay) {
  std::mt19937 rng(11);
  Layout l;
  l.vds_width = 8192;
  l.vds_height = 6144;
  l.tile_width = 256;
  l.tile_height = 192;
  constexpr int kSources = 1500;
  for (int r = 0; r < kSources; ++r)
    l.sources.push_back(
        {r,
         {static_cast<int>(rng() % 7000) - 500, static_cast<int>(rng() % 5000) - 400,
          1024 + static_cast<int>(rng() % 1500), 768 + static_cast<int>(rng() % 1100)},
         static_cast<int>(rng() % 64)});
  l.displays.push_back({0, {0, 0, 8192, 6144}});
  for (int d = 0; d < 16; ++d)
    l.displays.push_back({1 + d, {2048 * (d % 4), 1536 * (d / 4), 2048, 1536}});
  l.validate(kSources);
  for (Order o : {Order::front_to_back, Order::back_to_front}) {
    const Routes all = route(l, o);
    LocalRoutes mine;
    for (int r : {0, 1, 6, 16, 17, 700, kSources - 1}) {
      route_for(l, o, r, mine);
      EXPECT_EQ(tw::testing::share_disagreement(l, all, r, mine), "") << "rank " << r;
    }
  }
}

// A large search's first batch is bounded by a sample of its keys (every
// eighth of these 2048). Here the sampled sources are the ones a display's
// tiles take last (the frontmost under `under`, the backmost under `over`,
// or the reverse), so the bound lets almost everything into the batch and
// the router must cut it back to the smallest keys; sources in layer order,
// and the reverse, put the sample at the quantiles. Every share must still
// match the table.
TEST(Router, ASampleOfTheWrongKeysStillRoutesExactly) {
  for (int arrangement = 0; arrangement < 4; ++arrangement) {
    std::mt19937 rng(5 + arrangement);
    Layout l;
    l.vds_width = 4096;
    l.vds_height = 3072;
    l.tile_width = l.tile_height = 256;
    constexpr int kSources = 2048;
    for (int r = 0; r < kSources; ++r) {
      const int random_layer = 1 + static_cast<int>(rng() % 1000);
      const int layer = arrangement == 0   ? (r % 8 == 0 ? 0 : random_layer)
                        : arrangement == 1 ? (r % 8 == 0 ? 5000 : random_layer)
                        : arrangement == 2 ? r
                                           : kSources - r;
      l.sources.push_back(
          {r,
           {static_cast<int>(rng() % 3600) - 300, static_cast<int>(rng() % 2600) - 300,
            700 + static_cast<int>(rng() % 900), 500 + static_cast<int>(rng() % 700)},
           layer});
    }
    l.displays.push_back({0, {0, 0, 4096, 3072}});
    l.validate(kSources);
    for (Order o : {Order::front_to_back, Order::back_to_front}) {
      const Routes all = route(l, o);
      LocalRoutes mine;
      for (int r : {0, 16, 1000, kSources - 1}) {
        route_for(l, o, r, mine);
        EXPECT_EQ(tw::testing::share_disagreement(l, all, r, mine), "")
            << "rank " << r << ", arrangement " << arrangement;
      }
    }
  }
}

// route_for finds a source's tiles by multiplying with the reciprocal of the
// tile size, route() by dividing: both must agree at tile sizes of every
// shape (1, odd, one past a power of two, over a billion pixels) and at
// coordinates up to the largest a layout allows, where an inexact reciprocal
// would be one tile off.
TEST(Router, SharesAgreeAtAwkwardTileSizesAndHugeCoordinates) {
  struct Grid {
    std::int32_t vds_w, vds_h, tile_w, tile_h;
  };
  constexpr std::int32_t kMax = std::numeric_limits<std::int32_t>::max();
  const Grid grids[] = {{64, 48, 1, 1},
                        {1000, 777, 3, 7},
                        {4096, 4096, 255, 257},
                        {kMax, kMax, (1 << 30) + 1, (1 << 27) - 1},
                        {kMax, 4097, kMax / 3, 4097},
                        {kMax - 1, kMax, 46341, 1 << 30}};
  std::mt19937 rng(23);
  for (const Grid& g : grids) {
    Layout l;
    l.vds_width = g.vds_w;
    l.vds_height = g.vds_h;
    l.tile_width = g.tile_w;
    l.tile_height = g.tile_h;
    constexpr int kRanks = 12;
    const auto coordinate = [&](std::int32_t extent) {
      // Often at a tile edge or the VDS's, where a rounding error shows.
      switch (rng() % 4) {
        case 0:
          return static_cast<std::int32_t>(rng() % static_cast<std::uint32_t>(extent));
        case 1:
          return extent - 1 - static_cast<std::int32_t>(rng() % 3);
        default: {
          const std::int32_t tile = extent == g.vds_w ? g.tile_w : g.tile_h;
          const std::int32_t k = static_cast<std::int32_t>(
              rng() % static_cast<std::uint32_t>((extent - 1) / tile + 1));
          return std::min(extent - 1, k * tile + static_cast<std::int32_t>(rng() % 3) - 1);
        }
      }
    };
    for (int r = 0; r < kRanks; ++r) {
      const std::int32_t x = std::max(0, coordinate(g.vds_w));
      const std::int32_t y = std::max(0, coordinate(g.vds_h));
      const std::int32_t w =
          1 + static_cast<std::int32_t>(rng() % static_cast<std::uint32_t>(g.vds_w - x));
      const std::int32_t h =
          1 + static_cast<std::int32_t>(rng() % static_cast<std::uint32_t>(g.vds_h - y));
      l.sources.push_back({r, {x, y, w, h}, static_cast<int>(rng() % 5)});
    }
    l.displays.push_back({0, {0, 0, g.vds_w, g.vds_h}});
    l.validate(kRanks);
    for (Order o : {Order::front_to_back, Order::back_to_front}) {
      const Routes all = route(l, o);
      LocalRoutes mine;
      for (int r = 0; r < kRanks; ++r) {
        route_for(l, o, r, mine);
        EXPECT_EQ(tw::testing::share_disagreement(l, all, r, mine), "")
            << "rank " << r << ", tiles " << g.tile_w << "x" << g.tile_h;
      }
    }
  }
}

TEST(Router, SourcesWithoutPixelsCostNothing) {
  Layout l = small_layout();
  l.sources[1].rect.w = 0;  // declared an empty bounding box
  const Routes r = route(l, Order::front_to_back);
  std::size_t stages = 0;
  for (std::int32_t t = 0; t < r.tiles; ++t)
    for (std::int32_t s : r.stages(t)) {
      EXPECT_EQ(s, 0);
      ++stages;
    }
  EXPECT_EQ(stages, 6U);  // 300x300 at the origin touches 2 x 3 tiles of 256x128
}

// ---- routing record ----------------------------------------------------------

TEST(RoutingRecord, FlagsCarryFormatOperatorAndEmptiness) {
  for (const auto f : {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f})
    for (const auto op :
         {Operator::over, Operator::under, Operator::depth, Operator::max, Operator::add}) {
      const RoutingRecord r = make_record(3, 7, Rect{1, 2, 30, 40}, -5, f, op);
      EXPECT_EQ(record_format(r), f);
      EXPECT_EQ(record_operator(r), op);
      EXPECT_TRUE(record_has_pixels(r));
      EXPECT_EQ(source_of(r).rect, (Rect{1, 2, 30, 40}));
      EXPECT_EQ(source_of(r).layer, -5);
      EXPECT_EQ(check_record(r, 3, 7, f, op), "");
      EXPECT_FALSE(record_has_pixels(make_record(3, 7, Rect{1, 2, 0, 40}, 0, f, op)));
    }
}

TEST(RoutingRecord, MismatchesAreNamed) {
  const RoutingRecord r =
      make_record(2, 4, Rect{0, 0, 8, 8}, 0, PixelFormat::rgba8, Operator::under);
  EXPECT_NE(
      check_record(r, 2, 4, PixelFormat::rgba16, Operator::under).find("rank 2 composites rgba8"),
      std::string::npos);
  EXPECT_NE(check_record(r, 2, 5, PixelFormat::rgba8, Operator::under).find("rank 2 is at frame 4"),
            std::string::npos);
  EXPECT_NE(check_record(r, 1, 4, PixelFormat::rgba8, Operator::under).find("for rank 2"),
            std::string::npos);
}

}  // namespace
}  // namespace tw::routing
