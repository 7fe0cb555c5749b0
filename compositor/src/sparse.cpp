// Active-pixel scans. Colour pixels are 4, 8 or 16 bytes: a pixel is tested
// as one or two 64-bit words (or one 32-bit word), which the compiler turns
// into wide compares.
#include "tilewire/compositor/sparse.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace tw::compositor {
namespace {

bool pixel_nonzero(const std::byte* p, std::size_t bpp) noexcept {
  if (bpp == 4) {
    std::uint32_t v;
    std::memcpy(&v, p, 4);
    return v != 0;
  }
  std::uint64_t a, b = 0;
  std::memcpy(&a, p, 8);
  if (bpp == 16) std::memcpy(&b, p + 8, 8);
  return (a | b) != 0;
}

// First and last active pixel of a row, or false when there is none.
bool row_extent(const std::byte* row, std::size_t n, std::size_t bpp, std::size_t& first,
                std::size_t& last) noexcept {
  std::size_t i = 0;
  while (i < n && !pixel_nonzero(row + i * bpp, bpp))
    ++i;
  if (i == n) return false;
  std::size_t j = n - 1;
  while (j > i && !pixel_nonzero(row + j * bpp, bpp))
    --j;
  first = i;
  last = j;
  return true;
}

bool depth_active(float z) noexcept {
  return z < INFINITY;
}  // false for NaN and +inf

}  // namespace

Bounds active_bounds(Operator op, PixelFormat f, const void* color, const float* depth, int width,
                     int height, std::size_t stride) noexcept {
  Bounds b{width, height, 0, 0};
  const std::size_t bpp = bytes_per_pixel(f);
  const auto w = static_cast<std::size_t>(width > 0 ? width : 0);
  for (int y = 0; y < height; ++y) {
    std::size_t first = 0, last = 0;
    bool any = false;
    if (op == Operator::depth) {
      const float* z = depth + static_cast<std::size_t>(y) * w;
      std::size_t i = 0;
      while (i < w && !depth_active(z[i]))
        ++i;
      if (i < w) {
        std::size_t j = w - 1;
        while (j > i && !depth_active(z[j]))
          --j;
        first = i;
        last = j;
        any = true;
      }
    } else {
      any = row_extent(static_cast<const std::byte*>(color) + static_cast<std::size_t>(y) * stride,
                       w, bpp, first, last);
    }
    if (!any) continue;
    if (b.y1 == 0) b.y0 = y;
    b.y1 = y + 1;
    b.x0 = std::min(b.x0, static_cast<int>(first));
    b.x1 = std::max(b.x1, static_cast<int>(last) + 1);
  }
  if (b.y1 == 0) return Bounds{};
  return b;
}

bool is_transparent(PixelFormat f, const void* color, std::size_t n) noexcept {
  const auto* p = static_cast<const std::byte*>(color);
  const std::size_t bytes = n * bytes_per_pixel(f);
  std::uint64_t acc = 0;
  std::size_t i = 0;
  for (; i + 8 <= bytes; i += 8) {
    std::uint64_t v;
    std::memcpy(&v, p + i, 8);
    acc |= v;
  }
  for (; i < bytes; ++i)
    acc |= static_cast<std::uint64_t>(p[i]);
  return acc == 0;
}

std::size_t active_runs(PixelFormat f, const void* row, std::size_t n,
                        std::span<Run> out) noexcept {
  const auto* p = static_cast<const std::byte*>(row);
  const std::size_t bpp = bytes_per_pixel(f);
  std::size_t count = 0, i = 0;
  while (i < n && count < out.size()) {
    while (i < n && !pixel_nonzero(p + i * bpp, bpp))
      ++i;
    if (i == n) break;
    const std::size_t begin = i;
    while (i < n && pixel_nonzero(p + i * bpp, bpp))
      ++i;
    out[count++] = Run{static_cast<std::uint32_t>(begin), static_cast<std::uint32_t>(i)};
  }
  return count;
}

}  // namespace tw::compositor
