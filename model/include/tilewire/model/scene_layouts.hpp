// The scene layouts that tw-pipeline measures, the IceT peer draws and
// tw-model predicts: where each rank's image sits on the VDS
// (full overlap, a tile wall of partly overlapping sources, or random
// rectangles), the displays as a grid, and the pixels (translucent colour,
// or opaque surfaces with a depth plane whose nearest rank changes across
// the image).
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "tilewire/compositor/pixel.hpp"
#include "tilewire/routing/layout.hpp"

namespace tw::model {

enum class LayoutKind : std::uint8_t { full, wall, random };
LayoutKind layout_kind(std::string_view name);  // throws tw::Error naming a bad one

// Rank r's image on a `width` x `height` VDS: full overlap covers it; a wall
// puts the ranks on a near-square grid, each image a quarter larger than
// its cell and centred on it (neighbours overlap, images cross display
// edges); random draws a rectangle of 30-70 % of each side from the rank.
routing::Rect placement(LayoutKind kind, int rank, int ranks, int width, int height);

// `cols` x `rows` displays splitting the VDS, display d on rank d % ranks.
std::vector<routing::Display> display_grid(int cols, int rows, int width, int height, int ranks);

struct ScenePixels {
  std::vector<std::uint8_t> color;  // RGBA8, premultiplied
  std::vector<float> depth;         // depth scenes only
};
// Translucent colour that is never opaque (no pixel is skipped), or with
// `depth`, opaque colour and a smooth depth plane offset by the rank.
ScenePixels scene_pixels(int rank, int width, int height, bool depth);

}  // namespace tw::model
