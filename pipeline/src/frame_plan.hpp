// FramePlan: what one rank does in one frame, worked out from the layout and
// its routes before any packet moves: its stages (tile, packet grid,
// destinations, buffer place), its display tiles and the packet counts the
// progress loop waits for. A pure function of its inputs, tested alone.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "tilewire/routing/layout.hpp"
#include "tilewire/routing/router.hpp"

namespace tw::pipeline {

struct StagePlan {
  routing::StageRoute route;
  routing::Rect tile;
  std::int32_t rows_per_packet = 1;  // whole tile rows per packet
  std::int32_t packets = 0;
  std::uint32_t dest_begin = 0, dest_count = 0;  // range in FramePlan::dests
  std::size_t packet_base = 0;                   // index of packet 0 among all stage packets
  std::size_t buffer_offset = 0;                 // bytes into the stages' tile buffers
  std::int32_t next_in_tile = -1;  // this rank's next stage of the same tile (several images)
  bool direct = false;             // one remote destination: produce straight into its slot
  bool to_framebuffer = false;     // only destination is this rank's display, which holds the tile
};

struct FramePlan {
  std::vector<StagePlan> stages;                 // by tile, as the routes list them
  std::vector<std::int32_t> dests;               // destination ranks of every stage
  std::vector<std::int32_t> heads;               // stages that start a pipeline (no upstream)
  std::vector<std::int32_t> stage_of_tile;       // tile -> its first stage here, -1: not ours
  std::vector<std::int32_t> display_of_tile;     // tile -> index in routes.display_tiles, -1
  std::vector<std::uint32_t> display_packets;    // by display tile
  std::vector<std::size_t> display_packet_base;  // index of its packet 0 among display packets
  std::size_t stage_packets = 0;                 // packets of all stages
  std::size_t display_total = 0;                 // packets of all display tiles
  std::size_t buffer_bytes = 0;                  // tile buffers the stages need
  std::size_t expected = 0;                      // packets this rank receives
  std::size_t to_produce = 0;                    // packets its head stages produce
};

// Whole rows of a tile `tile_w` wide that fit a packet of `packet_bytes` (at
// least one; the pipeline checked a row fits).
std::int32_t rows_per_packet(std::size_t packet_bytes, std::int32_t tile_w,
                             std::size_t pixel_bytes) noexcept;

// The plan of rank `me`. `pixel_bytes` counts colour and depth; `framebuffer`
// is this rank's display rectangle (null: it shows none). Reuses `out`'s
// capacity, so a steady frame allocates nothing.
void plan_frame(const routing::Layout& layout, const routing::LocalRoutes& routes, int me,
                std::size_t packet_bytes, std::size_t pixel_bytes, const routing::Rect* framebuffer,
                FramePlan& out);

}  // namespace tw::pipeline
