// Pixel format conversion, exactly rounded: widening a source into a wider
// intermediate (RGBA8 -> RGBA16 is exact) and narrowing the finished tile
// once, at the display (so a mixed-precision pipeline rounds only there).
#pragma once

#include <cstddef>

#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

// Converts n pixels from `from` to `to` (src and dst must not overlap).
// Integer to integer and float to integer round to nearest (float values are
// clamped to [0, 1] first); integer to float is the nearest float of v / max.
void convert_pixels(PixelFormat from, PixelFormat to, const void* src, void* dst,
                    std::size_t n) noexcept;

}  // namespace tw::compositor
