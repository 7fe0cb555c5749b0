// Pixel formats and compositing operators. All colour formats carry
// premultiplied alpha; depth is a separate float32 plane beside the colour,
// except in rgb8_z24, a wire format of depth frames that packs both.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace tw::compositor {

enum class PixelFormat : std::uint8_t {
  rgba8,    // 4 x uint8, premultiplied; 4 bytes per pixel
  rgba16,   // 4 x uint16, premultiplied; 8 bytes per pixel
  rgba32f,  // 4 x float, premultiplied, nominal range [0, 1]; 16 bytes per pixel
  // Opaque RGB8 and a 24-bit depth code in two planes, 6 bytes per pixel
  // with its depth (depth24.hpp): how an opaque depth frame travels between
  // stages. Never a source's or a display's format; convert_pixels and
  // composite do not take it.
  rgb8_z24,
};

enum class Operator : std::uint8_t {
  over,   // dst = src + dst * (1 - src.a): src is in front (back-to-front order)
  under,  // dst = dst + src * (1 - dst.a): src is behind (front-to-back order)
  depth,  // nearest depth wins (needs depth planes); ties keep dst
  max,    // per-channel maximum (maximum intensity projection)
  add,    // per-channel sum, saturating for integer formats
};

constexpr std::size_t bytes_per_pixel(PixelFormat f) noexcept {
  switch (f) {
    case PixelFormat::rgba8:
      return 4;
    case PixelFormat::rgba16:
      return 8;
    case PixelFormat::rgba32f:
      return 16;
    case PixelFormat::rgb8_z24:
      return 6;
  }
  return 0;
}

std::string_view format_name(PixelFormat f) noexcept;
std::string_view operator_name(Operator op) noexcept;

}  // namespace tw::compositor
