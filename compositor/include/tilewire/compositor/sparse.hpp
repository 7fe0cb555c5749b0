// Sparse pixels: which part of an image can change a composite, so a source
// declares only its active bounding box, a stage skips empty rows and a fully
// transparent tile is never sent ("model only what a scene needs").
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

// Half-open pixel rectangle [x0, x1) x [y0, y1).
struct Bounds {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool empty() const noexcept { return x1 <= x0 || y1 <= y0; }
  int width() const noexcept { return empty() ? 0 : x1 - x0; }
  int height() const noexcept { return empty() ? 0 : y1 - y0; }
};

// A pixel is active when compositing it can change the destination. Colour
// operators: any bit of the pixel is non-zero (alpha 0 with colour is active:
// `over` and `add` add that colour). Operator::depth: its depth is below +inf
// (NaN is no surface and +inf only ties the background; ties keep the
// destination), whatever the colour.
//
// `color` rows are `stride` bytes apart; `depth` (Operator::depth only) is a
// dense width x height plane.
Bounds active_bounds(Operator op, PixelFormat f, const void* color, const float* depth, int width,
                     int height, std::size_t stride) noexcept;

// True when none of the n pixels is active for a colour operator (every bit
// zero): such a packet or tile is not sent.
bool is_transparent(PixelFormat f, const void* color, std::size_t n) noexcept;

// Run-length view of one row: the maximal runs [begin, end) of active pixels
// (colour operators), up to out.size() of them; returns how many were found.
// A stage composites run by run and skips the gaps.
struct Run {
  std::uint32_t begin = 0, end = 0;
};
std::size_t active_runs(PixelFormat f, const void* row, std::size_t n, std::span<Run> out) noexcept;

}  // namespace tw::compositor
