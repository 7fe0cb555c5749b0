// Router: from a layout to routes, a pure and deterministic function that
// every rank evaluates itself on the same exchanged records, so no route
// messages travel (docs/ARCHITECTURE.md, "The nouns").
//
// A tile's pipeline lists the sources that overlap it in pipeline order.
// Front to back (under, depth, max, add): larger layer first, equal layers by
// smaller rank, then smaller image index, first; back to front (over) is
// exactly the reverse, so both reach the same image; by rank (a commutative
// user operator) ignores layers. A rank's images that follow each other in a
// chain are one stage of that rank (no packet between them). The last stage sends the tile to every
// display whose rectangle the tile touches.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "tilewire/compositor/pixel.hpp"
#include "tilewire/routing/layout.hpp"

namespace tw::routing {

enum class Order : std::uint8_t { front_to_back, back_to_front, by_rank };
// `over` composites back to front; every other operator front to back (for
// depth, the earlier stage holds a tie, so the nearer one by (layer, rank) wins).
constexpr Order order_for(compositor::Operator op) noexcept {
  return op == compositor::Operator::over ? Order::back_to_front : Order::front_to_back;
}
// Sort key: ascending key is pipeline order (layer, then rank, then image).
std::uint64_t order_key(const Source& s, Order o) noexcept;

// Every tile's pipeline and displays (compressed rows). For tests, tools and
// small jobs; a rank that only needs its own work calls route_for().
struct Routes {
  std::int32_t tiles = 0;
  std::vector<std::uint32_t> stage_offset;  // tiles + 1
  std::vector<std::int32_t> stage_rank;     // pipeline order within each tile
  std::vector<std::int32_t> stage_image;    // beside stage_rank: which of the rank's images
  std::vector<std::uint32_t> display_offset;
  std::vector<std::int32_t> display_rank;

  std::span<const std::int32_t> stages(std::int32_t tile) const noexcept {
    return {stage_rank.data() + stage_offset[tile], stage_offset[tile + 1] - stage_offset[tile]};
  }
  std::span<const std::int32_t> displays(std::int32_t tile) const noexcept {
    return {display_rank.data() + display_offset[tile],
            display_offset[tile + 1] - display_offset[tile]};
  }
};
// O(S log S + overlaps). The layout must be valid.
Routes route(const Layout& layout, Order order);

// One stage this rank runs: its place in a tile's pipeline and its neighbours
// (-1: none, i.e. the head has no upstream and the last stage sends to the
// tile's displays). A stage composites one of the rank's images, or several
// that follow each other in the chain.
struct StageRoute {
  std::int32_t tile = 0;
  std::int32_t position = 0;  // chain index of its first image; 0 at the head
  std::int32_t upstream = -1;
  std::int32_t downstream = -1;
  std::int32_t layers = 1;  // sources in the tile's chain (its intermediate depends on it)
  // Its images, in chain order: LocalRoutes::stage_images[image_begin, +images).
  std::uint32_t image_begin = 0;
  std::int32_t images = 1;
};
// One tile this rank shows: which display of the layout, and the rank of the
// tile's last stage (the sender).
struct DisplayTile {
  std::int32_t tile = 0;
  std::int32_t display = 0;  // index into layout.displays
  std::int32_t tail = -1;
};
struct LocalRoutes {
  std::vector<StageRoute> stages;          // by tile, then position
  std::vector<std::int32_t> stage_images;  // image indices of the stages, in chain order
  std::vector<DisplayTile> display_tiles;  // by display, then tile; tiles with no source omitted
};
// This rank's share of route(): O(S + overlaps with this rank's own tiles and
// its displays' tiles). Reuses the capacity of `out`.
void route_for(const Layout& layout, Order order, std::int32_t rank, LocalRoutes& out);

}  // namespace tw::routing
