// Canvas: a small RGBA8 raster for the benchmarks' PNG plots (axes, dots,
// markers, a 3x5 pixel font for labels), so no plotting library is needed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tw::support {

struct Canvas {
  int w, h;
  std::vector<std::uint8_t> px;  // RGBA8, white to begin with
  Canvas(int width, int height);
  void dot(int x, int y, const std::uint8_t c[3]);
  void rect(int x0, int y0, int x1, int y1, const std::uint8_t c[3]);  // filled, inclusive
  // Labels: digits, lower-case letters, E and . - / ( ) = : (others blank).
  void text(int x, int y, const std::string& s, const std::uint8_t c[3], int scale = 2);
  // Shapes 0-4: square, cross, ring, triangle, diamond.
  void marker(int x, int y, int shape, const std::uint8_t c[3]);
  // Throws tw::Error naming the path when it cannot be written.
  void save_png(const std::string& path) const;
};

}  // namespace tw::support
