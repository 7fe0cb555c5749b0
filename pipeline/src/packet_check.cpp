// The receive path's first check (packet_check.hpp).
#include "packet_check.hpp"

#include <cstring>

namespace tw::pipeline {

using compositor::PixelFormat;
using routing::kPacketVersion;

std::size_t pixel_bytes(bool depth, PixelFormat format) noexcept {
  const bool depth_plane = depth && format != PixelFormat::rgb8_z24;
  return bytes_per_pixel(format) + (depth_plane ? sizeof(float) : 0);
}

std::size_t pixel_bytes(const FrameWork& w, PixelFormat format) noexcept {
  return pixel_bytes(w.depth, format);
}

std::string check_packet(const FrameWork& w, std::span<const std::byte> payload, PacketView& out) {
  routing::PacketHeader& h = out.header;
  if (payload.size() < sizeof(h)) return "a packet shorter than its header arrived";
  std::memcpy(&h, payload.data(), sizeof(h));
  if (h.version != kPacketVersion)
    return "a packet of version " + std::to_string(h.version) + " arrived (this build speaks " +
           std::to_string(kPacketVersion) + ")";
  if (h.frame != w.frame) return "a packet of frame " + std::to_string(h.frame) + " arrived";
  if (h.layout != w.layout_checksum)
    return "a packet for tile " + std::to_string(h.tile) + " routed by another layout (checksum " +
           std::to_string(h.layout) + ", this rank's " + std::to_string(w.layout_checksum) +
           "): the ranks' predicted layouts disagree";
  if (h.tile >= static_cast<std::uint32_t>(w.layout->tile_count()))
    return "a packet for tile " + std::to_string(h.tile) + " (the layout has " +
           std::to_string(w.layout->tile_count()) + ")";
  out.tile = w.layout->tile_rect(static_cast<std::int32_t>(h.tile));
  out.empty = (h.flags & routing::kPacketEmpty) != 0;
  out.to_display = (h.flags & routing::kPacketToDisplay) != 0;
  const unsigned format_value = routing::packet_format(h.flags);
  out.format = static_cast<PixelFormat>(format_value);
  // Displays get the sources' format; stages that, or their tile's
  // intermediate (no wider than the frame's widest; the engine checks the
  // tile's own once the stage is known). A packed depth frame: only packed;
  // any other frame: never packed (found by tests/fuzz/fuzz_packet.cpp).
  const bool packed = w.wire == PixelFormat::rgb8_z24;
  if (!out.empty &&
      (format_value > static_cast<unsigned>(PixelFormat::rgb8_z24) ||
       (packed && out.format != w.wire) ||
       (!packed && (out.format == PixelFormat::rgb8_z24 ||
                    (out.format != w.format &&
                     (out.to_display || bytes_per_pixel(out.format) > bytes_per_pixel(w.wire)))))))
    return "a packet for tile " + std::to_string(h.tile) + " in format " +
           std::to_string(format_value) + " (this frame sends " +
           (packed ? std::string(compositor::format_name(w.wire)) + " only"
                   : std::string(compositor::format_name(w.format)) +
                         (w.wire != w.format
                              ? " and up to " + std::string(compositor::format_name(w.wire))
                              : std::string()) +
                         (out.to_display
                              ? " to stages, " + std::string(compositor::format_name(w.format)) +
                                    " to displays"
                              : std::string())) +
           ")";
  const std::size_t want = out.empty ? 0
                                     : static_cast<std::size_t>(h.rows) *
                                           static_cast<std::size_t>(out.tile.w) *
                                           pixel_bytes(w, out.format);
  if (h.rows == 0 || h.row0 + h.rows > out.tile.h || payload.size() != sizeof(h) + want)
    return "a malformed packet for tile " + std::to_string(h.tile) + " (rows " +
           std::to_string(h.row0) + "+" + std::to_string(h.rows) + ", " +
           std::to_string(payload.size()) + " bytes)";
  out.pixels = out.empty ? nullptr : payload.data() + sizeof(h);
  return {};
}

}  // namespace tw::pipeline
