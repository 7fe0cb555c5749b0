// The scene layouts (see tilewire/model/scene_layouts.hpp).
#include "tilewire/model/scene_layouts.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "tilewire/compositor/depth24.hpp"
#include "tilewire/core/error.hpp"

namespace tw::model {

LayoutKind layout_kind(std::string_view name) {
  if (name == "full") return LayoutKind::full;
  if (name == "wall") return LayoutKind::wall;
  if (name == "random") return LayoutKind::random;
  throw Error("tw-pipeline: layout '" + std::string(name) + "' is not full, wall or random");
}

routing::Rect placement(LayoutKind kind, int rank, int ranks, int width, int height) {
  if (kind == LayoutKind::full) return {0, 0, width, height};
  if (kind == LayoutKind::wall) {
    const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(ranks))));
    const int rows = (ranks + cols - 1) / cols;
    const int cw = width / cols, ch = height / rows;
    const int w = std::min(width, cw + cw / 4), h = std::min(height, ch + ch / 4);
    const int cx = (rank % cols) * cw + cw / 2, cy = (rank / cols) * ch + ch / 2;
    return {std::clamp(cx - w / 2, 0, width - w), std::clamp(cy - h / 2, 0, height - h), w, h};
  }
  std::mt19937 rng(4099U + 31U * static_cast<unsigned>(rank));
  const int w = width * (30 + static_cast<int>(rng() % 41)) / 100;
  const int h = height * (30 + static_cast<int>(rng() % 41)) / 100;
  return {static_cast<int>(rng() % static_cast<unsigned>(width - w + 1)),
          static_cast<int>(rng() % static_cast<unsigned>(height - h + 1)), w, h};
}

std::vector<routing::Display> display_grid(int cols, int rows, int width, int height, int ranks) {
  std::vector<routing::Display> d;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const int x0 = width * c / cols, x1 = width * (c + 1) / cols;
      const int y0 = height * r / rows, y1 = height * (r + 1) / rows;
      d.push_back({static_cast<int>(d.size()) % ranks, {x0, y0, x1 - x0, y1 - y0}});
    }
  return d;
}

ScenePixels scene_pixels(int rank, int width, int height, bool depth) {
  std::mt19937 rng(static_cast<unsigned>(rank) + 1U);
  ScenePixels p;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  p.color.resize(4 * n);
  if (depth) p.depth.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned a = depth ? 255U : 1 + rng() % 254;  // translucent: never opaque
    for (int c = 0; c < 3; ++c)
      p.color[4 * i + static_cast<std::size_t>(c)] = static_cast<std::uint8_t>(rng() % (a + 1));
    p.color[4 * i + 3] = static_cast<std::uint8_t>(a);
    if (depth) {
      const double x = static_cast<double>(i % static_cast<std::size_t>(width)) / width;
      const std::size_t row = i / static_cast<std::size_t>(width);  // whole rows above
      const double y = static_cast<double>(row) / height;
      // As a GPU's 24-bit depth buffer reads back (so DepthWire::opaque24
      // carries the scene exactly).
      p.depth[i] = compositor::depth24_depth(compositor::depth24_code(
          static_cast<float>(0.5 + 0.4 * std::sin(9.0 * x + rank) * std::cos(7.0 * y - rank))));
    }
  }
  return p;
}

}  // namespace tw::model
