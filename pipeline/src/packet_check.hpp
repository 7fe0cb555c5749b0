// The receive path's first check: a packet a peer wrote into this rank's
// ring, held against what the frame allows before any of its bytes is used
// (StageEngine::pump_receivers; fuzzed by tests/fuzz/fuzz_packet.cpp).
// Nothing here trusts the peer: the header is copied out, every field is
// checked, the size is computed from the layout, not read from the packet.
#pragma once

#include <cstddef>
#include <span>
#include <string>

#include "stage_engine.hpp"
#include "tilewire/routing/packet.hpp"

namespace tw::pipeline {

// Bytes of one pixel in `format` in this frame, with its depth (the depth
// operator's float plane; none in the packed 24-bit format).
std::size_t pixel_bytes(const FrameWork& w, compositor::PixelFormat format) noexcept;
// The same before a FrameWork exists: `depth` is FrameWork::depth.
std::size_t pixel_bytes(bool depth, compositor::PixelFormat format) noexcept;

// A packet that passed: its header, its tile's rectangle, the rows' format
// and where they start (null when it carries none).
struct PacketView {
  routing::PacketHeader header;
  Rect tile;
  compositor::PixelFormat format = compositor::PixelFormat::rgba8;
  bool empty = false, to_display = false;
  const std::byte* pixels = nullptr;
};

// Empty when `payload` is a well-formed packet of frame `w` (`out` then
// describes it); else what is wrong, naming the field and the tile. Whether
// the tile is one this rank expects from that peer is the engine's check.
// Allocates only for a refused packet.
std::string check_packet(const FrameWork& w, std::span<const std::byte> payload, PacketView& out);

}  // namespace tw::pipeline
