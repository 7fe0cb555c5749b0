// Canvas drawing and its PNG output (through the pipeline's PNG writer).
#include "canvas.hpp"

#include <cstdlib>
#include <cstring>
#include <map>

#include "tilewire/pipeline/display_sink.hpp"

namespace tw::support {
namespace {

// A 3x5 pixel font for the labels the plots need (rows top to bottom, 3 bits each).
const std::map<char, std::uint16_t>& font() {
  static const std::map<char, std::uint16_t> f = {
      {'0', 0b111101101101111}, {'1', 0b010110010010111},
      {'2', 0b111001111100111}, {'3', 0b111001111001111},
      {'4', 0b101101111001001}, {'5', 0b111100111001111},
      {'6', 0b111100111101111}, {'7', 0b111001001001001},
      {'8', 0b111101111101111}, {'9', 0b111101111001111},
      {'.', 0b000000000000010}, {'-', 0b000000111000000},
      {'/', 0b001001010100100}, {' ', 0},
      {'a', 0b000111101111101}, {'b', 0b100100111101111},
      {'d', 0b001001111101111}, {'e', 0b000111111100111},
      {'g', 0b000111101111001}, {'h', 0b100100111101101},
      {'l', 0b110010010010111}, {'m', 0b000111111101101},
      {'n', 0b000110101101101}, {'o', 0b000111101101111},
      {'p', 0b000111101111100}, {'r', 0b000111100100100},
      {'s', 0b000111100001111}, {'t', 0b010111010010011},
      {'u', 0b000101101101111}, {'v', 0b000101101101010},
      {'x', 0b000101010101101}, {'f', 0b011010111010010},
      {'c', 0b000111100100111}, {'i', 0b010000010010010},
      {'k', 0b100101110101101}, {'w', 0b000101101111111},
      {'y', 0b000101111001111}, {'(', 0b010100100100010},
      {')', 0b010001001001010}, {'=', 0b000111000111000},
      {'E', 0b111100111100111}, {':', 0b000010000010000}};
  return f;
}

}  // namespace

Canvas::Canvas(int width, int height)
    : w(width),
      h(height),
      px(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 4, 255) {}

void Canvas::dot(int x, int y, const std::uint8_t c[3]) {
  if (x < 0 || y < 0 || x >= w || y >= h) return;
  std::uint8_t* p = &px[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                         static_cast<std::size_t>(x)) *
                        4];
  p[0] = c[0], p[1] = c[1], p[2] = c[2], p[3] = 255;
}

void Canvas::rect(int x0, int y0, int x1, int y1, const std::uint8_t c[3]) {
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x)
      dot(x, y, c);
}

void Canvas::text(int x, int y, const std::string& s, const std::uint8_t c[3], int scale) {
  for (char ch : s) {
    const auto it = font().find(ch);
    const std::uint16_t g = it != font().end() ? it->second : 0;
    for (int r = 0; r < 5; ++r)
      for (int col = 0; col < 3; ++col)
        if ((g >> (14 - (r * 3 + col))) & 1)
          rect(x + col * scale, y + r * scale, x + col * scale + scale - 1,
               y + r * scale + scale - 1, c);
    x += 4 * scale;
  }
}

void Canvas::marker(int x, int y, int shape, const std::uint8_t c[3]) {
  for (int dy = -5; dy <= 5; ++dy)
    for (int dx = -5; dx <= 5; ++dx) {
      const bool on = shape == 0   ? (std::abs(dx) <= 4 && std::abs(dy) <= 4)             // square
                      : shape == 1 ? (std::abs(dx) == std::abs(dy))                       // cross
                      : shape == 2 ? (dx * dx + dy * dy <= 25 && dx * dx + dy * dy >= 9)  // ring
                      : shape == 3 ? (dy >= -4 && dy <= 4 && std::abs(dx) <= (dy + 5) / 2)
                                   : (std::abs(dx) + std::abs(dy) <= 5);  // triangle, diamond
      if (on) dot(x + dx, y + dy, c);
    }
}

void Canvas::save_png(const std::string& path) const {
  pipeline::Framebuffer fb;
  fb.reset(compositor::PixelFormat::rgba8, pipeline::Rect{0, 0, w, h}, 0, false);
  std::memcpy(fb.color.data(), px.data(), px.size());
  pipeline::write_png(fb, path);
}

}  // namespace tw::support
