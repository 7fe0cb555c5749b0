// What the receive-path fuzz targets share: a frame read from the first
// fuzzer bytes (operator, formats in flight, frame number, layout checksum,
// VDS and tile size), and the oracle for a packet the check accepted,
// written from the wire format's definition: a tile of the layout, rows
// inside it, a format this frame may carry on that path, and exactly the
// bytes its rows take. A packet that breaks one traps.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>

#include "fuzz_input.hpp"
#include "packet_check.hpp"

namespace tw::fuzz {

inline compositor::PixelFormat wider(compositor::PixelFormat f) {
  return f == compositor::PixelFormat::rgba8 ? compositor::PixelFormat::rgba16
                                             : compositor::PixelFormat::rgba32f;
}

// `w` and `l` from the input; w.layout points at `l`.
inline void read_frame(Reader& in, pipeline::FrameWork& w, pipeline::Layout& l) {
  using compositor::Operator;
  using compositor::PixelFormat;
  w.op = in.next(0, 1) == 0 ? Operator::under : Operator::depth;
  w.depth = w.op == Operator::depth;
  w.format = static_cast<PixelFormat>(in.next(0, 2));
  switch (in.next(0, 3)) {
    case 0:
      w.wire = w.format;
      break;
    case 1:
      w.wire = wider(w.format);
      break;
    case 2:
      w.wire = PixelFormat::rgba32f;
      break;
    default:
      w.wire = w.op == Operator::depth && w.format == PixelFormat::rgba8 ? PixelFormat::rgb8_z24
                                                                         : w.format;
  }
  w.frame = static_cast<std::uint32_t>(in.next(0, 3));
  w.layout_checksum = static_cast<std::uint32_t>(in.next(0, 3));
  l.vds_width = in.next(1, 600);
  l.vds_height = in.next(1, 600);
  l.tile_width = std::min(in.next(1, 256), l.vds_width);
  l.tile_height = std::min(in.next(1, 256), l.vds_height);
  w.layout = &l;
}

// `payload` was accepted by check_packet into `v`.
inline void check_accepted(const pipeline::FrameWork& w, const pipeline::Layout& l,
                           std::span<const std::byte> payload, const pipeline::PacketView& v) {
  using compositor::Operator;
  using compositor::PixelFormat;
  check(payload.size() >= sizeof(tw::routing::PacketHeader));
  const tw::routing::PacketHeader& h = v.header;
  // The oracle, from the wire format's definition.
  check(h.version == tw::routing::kPacketVersion);
  check(h.frame == w.frame && h.layout == w.layout_checksum);
  check(h.tile < static_cast<std::uint32_t>(l.tiles_x() * l.tiles_y()));
  const std::int32_t tx = static_cast<std::int32_t>(h.tile) % l.tiles_x();
  const std::int32_t ty = static_cast<std::int32_t>(h.tile) / l.tiles_x();
  const std::int32_t tile_w = std::min(l.tile_width, l.vds_width - tx * l.tile_width);
  const std::int32_t tile_h = std::min(l.tile_height, l.vds_height - ty * l.tile_height);
  check(v.tile.w == tile_w && v.tile.h == tile_h && v.tile.x == tx * l.tile_width &&
        v.tile.y == ty * l.tile_height);
  check(h.rows >= 1 && h.row0 + h.rows <= tile_h);
  if (v.empty) {
    check(v.pixels == nullptr && payload.size() == sizeof(h));
    return;
  }
  const unsigned f = (h.flags >> 8) & 3U;
  check(static_cast<unsigned>(v.format) == f);
  const bool packed = w.wire == PixelFormat::rgb8_z24;
  const std::size_t colour[4] = {4, 8, 16, 6};
  if (packed) {
    check(f == 3);
  } else {
    check(f != 3);
    check(f == static_cast<unsigned>(w.format) ||
          (!v.to_display && colour[f] <= colour[static_cast<unsigned>(w.wire)]));
  }
  const std::size_t depth = w.op == Operator::depth && f != 3 ? 4 : 0;
  const std::size_t rows_bytes =
      static_cast<std::size_t>(h.rows) * static_cast<std::size_t>(tile_w) * (colour[f] + depth);
  check(payload.size() == sizeof(h) + rows_bytes);
  check(v.pixels == payload.data() + sizeof(h));
  // Touch the rows as a stage would: ASan traps a byte outside the input.
  std::uint8_t sum = 0;
  for (std::size_t i = 0; i < rows_bytes; ++i)
    sum = static_cast<std::uint8_t>(sum + static_cast<std::uint8_t>(v.pixels[i]));
  volatile std::uint8_t sink = sum;
  (void)sink;
}

}  // namespace tw::fuzz
