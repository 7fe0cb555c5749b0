// plan_frame: the stage table, destinations and packet grid of one frame.
#include "frame_plan.hpp"

#include <algorithm>

namespace tw::pipeline {

using routing::Display;
using routing::DisplayTile;
using routing::Layout;
using routing::Rect;
using routing::StageRoute;

std::int32_t rows_per_packet(std::size_t packet_bytes, std::int32_t tile_w,
                             std::size_t pixel_bytes) noexcept {
  const std::size_t row = static_cast<std::size_t>(tile_w) * pixel_bytes;
  return static_cast<std::int32_t>(std::max<std::size_t>(1, packet_bytes / row));
}

void plan_frame(const Layout& layout, const routing::LocalRoutes& routes, int me,
                std::size_t packet_bytes, std::size_t pixel_bytes, const Rect* framebuffer,
                FramePlan& out) {
  out.stages.clear();
  out.dests.clear();
  out.heads.clear();
  out.stage_of_tile.assign(static_cast<std::size_t>(layout.tile_count()), -1);
  out.display_of_tile.assign(static_cast<std::size_t>(layout.tile_count()), -1);
  out.stage_packets = out.display_total = out.buffer_bytes = out.expected = out.to_produce = 0;

  const std::int32_t tx = layout.tiles_x();
  for (const StageRoute& r : routes.stages) {
    StagePlan s;
    s.route = r;
    s.tile = layout.tile_rect(r.tile);
    s.rows_per_packet = rows_per_packet(packet_bytes, s.tile.w, pixel_bytes);
    s.packets = (s.tile.h + s.rows_per_packet - 1) / s.rows_per_packet;
    s.dest_begin = static_cast<std::uint32_t>(out.dests.size());
    if (r.downstream >= 0) {
      out.dests.push_back(r.downstream);
    } else {
      // The last stage sends to every display whose rectangle the tile touches.
      for (const Display& d : layout.displays) {
        const Layout::TileSpan sp = layout.tiles_of(d.rect);
        const std::int32_t x = r.tile % tx, y = r.tile / tx;
        if (x >= sp.tx0 && x < sp.tx1 && y >= sp.ty0 && y < sp.ty1) out.dests.push_back(d.rank);
      }
    }
    s.dest_count = static_cast<std::uint32_t>(out.dests.size()) - s.dest_begin;
    s.direct = s.dest_count == 1 && out.dests[s.dest_begin] != me;
    s.to_framebuffer = s.dest_count == 1 && out.dests[s.dest_begin] == me &&
                       framebuffer != nullptr && intersect(s.tile, *framebuffer) == s.tile;
    s.packet_base = out.stage_packets;
    out.stage_packets += static_cast<std::size_t>(s.packets);
    s.buffer_offset = out.buffer_bytes;
    out.buffer_bytes += static_cast<std::size_t>(s.packets) *
                        static_cast<std::size_t>(s.rows_per_packet) *
                        static_cast<std::size_t>(s.tile.w) * pixel_bytes;
    // Stages come by tile, then position: a second stage of a tile (another
    // of this rank's images, further down the chain) follows the first.
    std::int32_t& first = out.stage_of_tile[static_cast<std::size_t>(r.tile)];
    if (first < 0)
      first = static_cast<std::int32_t>(out.stages.size());
    else
      out.stages.back().next_in_tile = static_cast<std::int32_t>(out.stages.size());
    if (r.upstream < 0) {
      out.heads.push_back(static_cast<std::int32_t>(out.stages.size()));
      out.to_produce += static_cast<std::size_t>(s.packets);
    } else {
      out.expected += static_cast<std::size_t>(s.packets);
    }
    out.stages.push_back(s);
  }

  out.display_packets.assign(routes.display_tiles.size(), 0);
  out.display_packet_base.assign(routes.display_tiles.size(), 0);
  for (std::size_t i = 0; i < routes.display_tiles.size(); ++i) {
    const DisplayTile& d = routes.display_tiles[i];
    out.display_of_tile[static_cast<std::size_t>(d.tile)] = static_cast<std::int32_t>(i);
    const Rect t = layout.tile_rect(d.tile);
    const std::int32_t rpp = rows_per_packet(packet_bytes, t.w, pixel_bytes);
    out.display_packets[i] = static_cast<std::uint32_t>((t.h + rpp - 1) / rpp);
    out.display_packet_base[i] = out.display_total;
    out.display_total += out.display_packets[i];
    if (d.tail != me) out.expected += out.display_packets[i];
  }
}

}  // namespace tw::pipeline
