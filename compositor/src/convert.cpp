// convert_pixels: per channel, exactly rounded.
#include "tilewire/compositor/convert.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace tw::compositor {
namespace {

double max_of(PixelFormat f) {
  return f == PixelFormat::rgba8 ? 255.0 : f == PixelFormat::rgba16 ? 65535.0 : 1.0;
}

}  // namespace

void convert_pixels(PixelFormat from, PixelFormat to, const void* src, void* dst,
                    std::size_t n) noexcept {
  const std::size_t values = 4 * n;
  if (from == to) {
    std::memcpy(dst, src, values * (bytes_per_pixel(from) / 4));
    return;
  }
  if (from == PixelFormat::rgba8 && to == PixelFormat::rgba16) {  // exact: v * 257
    const auto* s = static_cast<const std::uint8_t*>(src);
    auto* d = static_cast<std::uint16_t*>(dst);
    for (std::size_t i = 0; i < values; ++i)
      d[i] = static_cast<std::uint16_t>(s[i] * 257U);
    return;
  }
  if (from == PixelFormat::rgba16 && to == PixelFormat::rgba8) {
    // round(v * 255 / 65535) = (v * 255 + 32767) / 65535 for every v (the
    // fraction is never exactly one half: 65535 is odd).
    const auto* s = static_cast<const std::uint16_t*>(src);
    auto* d = static_cast<std::uint8_t*>(dst);
    for (std::size_t i = 0; i < values; ++i)
      d[i] = static_cast<std::uint8_t>((s[i] * 255U + 32767U) / 65535U);
    return;
  }
  // Through double: every integer value and float is exact there.
  const double from_max = max_of(from), to_max = max_of(to);
  for (std::size_t i = 0; i < values; ++i) {
    double v;
    switch (from) {
      case PixelFormat::rgba8:
        v = static_cast<const std::uint8_t*>(src)[i] / from_max;
        break;
      case PixelFormat::rgba16:
        v = static_cast<const std::uint16_t*>(src)[i] / from_max;
        break;
      default:
        v = std::clamp(static_cast<double>(static_cast<const float*>(src)[i]), 0.0, 1.0);
        break;
    }
    switch (to) {
      case PixelFormat::rgba8:
        static_cast<std::uint8_t*>(dst)[i] = static_cast<std::uint8_t>(std::lround(v * to_max));
        break;
      case PixelFormat::rgba16:
        static_cast<std::uint16_t*>(dst)[i] = static_cast<std::uint16_t>(std::lround(v * to_max));
        break;
      default:
        static_cast<float*>(dst)[i] = static_cast<float>(v);
        break;
    }
  }
}

}  // namespace tw::compositor
