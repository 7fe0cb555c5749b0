// A random layout for the routing and frame-plan tests: any VDS and tile
// size, sources partly off the VDS, few layers (many ties), ranks without
// pixels, and a wall of `displays` columns.
#pragma once

#include <random>

#include "tilewire/routing/layout.hpp"

namespace tw::testing {

// max_images > 1: each rank holds 0..max_images images (several blocks).
inline routing::Layout random_layout(std::mt19937& rng, int ranks, int displays,
                                     int max_images = 1) {
  routing::Layout l;
  l.vds_width = 200 + static_cast<int>(rng() % 800);
  l.vds_height = 200 + static_cast<int>(rng() % 600);
  l.tile_width = 16 + static_cast<int>(rng() % 180);
  l.tile_height = 16 + static_cast<int>(rng() % 180);
  for (int r = 0; r < ranks; ++r) {
    if (rng() % 8 == 0) continue;  // a rank without pixels this frame
    const int images = max_images > 1 ? static_cast<int>(rng() % (max_images + 1)) : 1;
    for (int i = 0; i < images; ++i) {
      const int w = static_cast<int>(rng() % 500), h = static_cast<int>(rng() % 400);
      l.sources.push_back(
          {r,
           {static_cast<int>(rng() % 1000) - 200, static_cast<int>(rng() % 800) - 200, w, h},
           static_cast<int>(rng() % 4),  // few layers: many ties
           i});
    }
  }
  // A wall: `displays` columns side by side (any rank may own one).
  const int cols = displays;
  for (int d = 0; d < cols; ++d) {
    const int x0 = l.vds_width * d / cols, x1 = l.vds_width * (d + 1) / cols;
    l.displays.push_back({d, {x0, 0, x1 - x0, l.vds_height}});  // displays <= ranks
  }
  return l;
}

}  // namespace tw::testing
