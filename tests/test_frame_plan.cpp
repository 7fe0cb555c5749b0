// The stage engine's per-frame plan alone (no transport): packet grid,
// destinations, heads, and that every packet some rank sends is one that
// another rank expects.
#include <gtest/gtest.h>

#include <map>
#include <random>

#include "frame_plan.hpp"
#include "random_layout.hpp"

namespace tw::pipeline {
namespace {

using routing::Layout;
using routing::LocalRoutes;
using routing::Order;
using routing::Rect;

Layout two_sources_one_display() {
  Layout l;
  l.vds_width = 300;  // two tile columns: 256 and 44 pixels wide
  l.vds_height = 100;
  l.tile_width = l.tile_height = 256;
  l.sources = {{0, Rect{0, 0, 300, 100}, 1}, {1, Rect{0, 0, 300, 100}, 0}};
  l.displays = {{1, Rect{0, 0, 300, 100}}};
  return l;
}

TEST(FramePlan, PacketGridIsWholeRowsOfEachTile) {
  EXPECT_EQ(rows_per_packet(65536, 256, 4), 64);
  EXPECT_EQ(rows_per_packet(65536, 256, 8), 32);
  EXPECT_EQ(rows_per_packet(100, 256, 4), 1);  // never zero rows
  const Layout l = two_sources_one_display();
  LocalRoutes r;
  routing::route_for(l, Order::front_to_back, 0, r);
  FramePlan p;
  plan_frame(l, r, 0, 16384, 4, nullptr, p);
  ASSERT_EQ(p.stages.size(), 2U);
  EXPECT_EQ(p.stages[0].rows_per_packet, 16);  // 256 px * 4 B = 1 KiB a row
  EXPECT_EQ(p.stages[0].packets, 7);           // 100 rows in 16-row packets
  EXPECT_EQ(p.stages[1].tile.w, 44);
  EXPECT_EQ(p.stages[1].rows_per_packet, 93);  // narrow edge tile: more rows fit
  EXPECT_EQ(p.stages[1].packets, 2);
  EXPECT_EQ(p.stage_packets, 9U);
  EXPECT_EQ(p.stages[1].packet_base, 7U);
  EXPECT_EQ(p.stages[1].buffer_offset, 7U * 16 * 256 * 4);
}

TEST(FramePlan, HeadSendsDownstreamAndTheLastStageToItsDisplay) {
  const Layout l = two_sources_one_display();
  const Rect fb{0, 0, 300, 100};
  FramePlan head, tail;
  LocalRoutes r0, r1;
  routing::route_for(l, Order::front_to_back, 0, r0);
  routing::route_for(l, Order::front_to_back, 1, r1);
  plan_frame(l, r0, 0, 65536, 4, nullptr, head);
  plan_frame(l, r1, 1, 65536, 4, &fb, tail);
  // Rank 0 (layer 1) heads both tiles and sends to rank 1; it expects nothing.
  EXPECT_EQ(head.heads.size(), 2U);
  EXPECT_EQ(head.expected, 0U);
  EXPECT_EQ(head.to_produce, 3U);  // 2 packets of 64 rows, and the narrow tile in 1
  for (const StagePlan& s : head.stages) {
    ASSERT_EQ(s.dest_count, 1U);
    EXPECT_EQ(head.dests[s.dest_begin], 1);
    EXPECT_TRUE(s.direct);
    EXPECT_FALSE(s.to_framebuffer);
  }
  // Rank 1 is the last stage and the display: it writes into its framebuffer.
  EXPECT_TRUE(tail.heads.empty());
  EXPECT_EQ(tail.expected, 3U);  // upstream packets only: its display tiles are its own
  for (const StagePlan& s : tail.stages) {
    EXPECT_TRUE(s.to_framebuffer);
    EXPECT_FALSE(s.direct);
  }
  EXPECT_EQ(tail.display_total, 3U);
  EXPECT_EQ(tail.display_of_tile[1], 1);
  EXPECT_EQ(head.stage_of_tile[1], 1);
}

TEST(FramePlan, ATileOnTwoDisplaysGoesToBoth) {
  Layout l;
  l.vds_width = 256;
  l.vds_height = 256;
  l.tile_width = l.tile_height = 256;
  l.sources = {{0, Rect{0, 0, 256, 256}, 0}};
  l.displays = {{1, Rect{0, 0, 128, 256}}, {2, Rect{128, 0, 128, 256}}};
  LocalRoutes r;
  routing::route_for(l, Order::front_to_back, 0, r);
  FramePlan p;
  plan_frame(l, r, 0, 65536, 4, nullptr, p);
  ASSERT_EQ(p.stages.size(), 1U);
  ASSERT_EQ(p.stages[0].dest_count, 2U);
  EXPECT_EQ(p.dests[0], 1);
  EXPECT_EQ(p.dests[1], 2);
  EXPECT_FALSE(p.stages[0].direct);  // two destinations: produced once, then sent to each
}

// Conservation: over all ranks, the packets sent to a rank other than the
// sender equal the packets ranks expect. A plan that miscounts either side
// makes the progress loop wait forever (or end early).
TEST(FramePlan, EveryPacketSentIsExpectedSomewhere) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    const int ranks = 1 + static_cast<int>(rng() % 9);
    const int displays = 1 + static_cast<int>(rng() % static_cast<unsigned>(ranks));
    const Layout l = testing::random_layout(rng, ranks, displays);
    l.validate(ranks);
    const std::size_t px = 4 + 4 * (rng() % 2);
    const std::size_t packet = 2048 + rng() % 65536;
    for (const Order o : {Order::front_to_back, Order::back_to_front}) {
      std::size_t sent = 0, expected = 0;
      for (int me = 0; me < ranks; ++me) {
        LocalRoutes r;
        routing::route_for(l, o, me, r);
        const Rect* fb = nullptr;
        for (const auto& d : l.displays)
          if (d.rank == me) fb = &d.rect;
        FramePlan p;
        plan_frame(l, r, me, packet, px, fb, p);
        expected += p.expected;
        for (const StagePlan& s : p.stages)
          for (std::uint32_t k = 0; k < s.dest_count; ++k)
            if (p.dests[s.dest_begin + k] != me) sent += static_cast<std::size_t>(s.packets);
      }
      ASSERT_EQ(sent, expected) << "trial " << trial;
    }
  }
}

}  // namespace
}  // namespace tw::pipeline
