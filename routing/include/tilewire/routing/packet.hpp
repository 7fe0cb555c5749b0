// PacketHeader: the wire format at the start of every pipeline packet (after
// the channel's SlotHeader). A packet carries whole rows of one tile: the
// colour rows, then (depth operator only) the depth rows.
#pragma once

#include <cstdint>
#include <type_traits>

namespace tw::routing {

// Version 2: the rows' pixel format travels in the flags (mixed precision).
// Version 3: the sender's layout checksum (predicted layouts), and 32 bytes,
// so the rows after the slot header stay 32-byte aligned.
// Version 4: the receiving stage's chain position (a rank with several
// images may run several stages of one tile).
inline constexpr std::uint16_t kPacketVersion = 4;
inline constexpr std::uint16_t kPacketEmpty = 1U << 0;      // no pixels follow: all background
inline constexpr std::uint16_t kPacketToDisplay = 1U << 1;  // from a tile's last stage to a display
// Bit 2: reserved. It was an abort flag; a lost rank is now told out of
// band (ChannelHub::abort), which needs no credit or grant, and a build
// that still sent it cannot connect to this one (its credit region is
// another size).
// Bits 8-9: the pixel format of the rows (compositor::PixelFormat's value).
// One tile's packets may differ: a head sends its own pixels as they are,
// middle stages a wider intermediate, the last stage the display's format.
inline constexpr unsigned kPacketFormatShift = 8;
inline constexpr std::uint16_t kPacketFormatMask = 3U << kPacketFormatShift;

inline constexpr unsigned packet_format(std::uint16_t flags) noexcept {
  return (flags & kPacketFormatMask) >> kPacketFormatShift;
}
inline constexpr std::uint16_t packet_format_flags(unsigned format) noexcept {
  return static_cast<std::uint16_t>((format << kPacketFormatShift) & kPacketFormatMask);
}

struct PacketHeader {
  std::uint32_t frame = 0;  // frame number; a packet of another frame is an error
  std::uint32_t tile = 0;   // tile index in the layout's row-major grid
  std::uint16_t row0 = 0;   // first tile row carried
  std::uint16_t rows = 0;   // rows carried (pixels = rows * tile width)
  std::uint16_t flags = 0;  // kPacket*
  std::uint16_t version = kPacketVersion;
  // The checksum of the frame's layout as the sender computed it (a
  // predicted layout; 0 for an exchanged one, the same everywhere by
  // construction): a receiver whose own differs names the disagreement.
  std::uint32_t layout = 0;
  // Stage packets: the chain position of the stage they are for (the
  // sender's position plus its image count). Display packets: 0.
  std::uint32_t stage = 0;
  std::uint32_t reserved[2] = {0, 0};
};
static_assert(sizeof(PacketHeader) == 32 && alignof(PacketHeader) == 4);
static_assert(std::is_trivially_copyable_v<PacketHeader>);

}  // namespace tw::routing
