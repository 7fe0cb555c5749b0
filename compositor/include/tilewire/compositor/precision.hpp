// Scene-driven precision: the cheapest pixel format whose worst-case error
// for a given operator and number of layers stays within a budget.
#pragma once

#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

// Worst-case error, in 8-bit LSB, of compositing `layers` premultiplied
// layers (colour <= alpha, exactly representable in the format) with `op`,
// against the float64 reference of the same inputs. Derivation and the
// adversarial search that tries to break it: docs/ACCURACY.md.
//
// Each blend step rounds each channel once (integer formats: at most half a
// quantum; float32: three roundings of values <= 1, within 2 half-ulps of
// 1). Back to front (`over`) the state's error is only scaled by (1 - a) of
// the exact front layer: bound = (layers - 1) * step. Front to back
// (`under`) the accumulated alpha is rounded too, and its error multiplies
// every later layer's colour: the sum of the colour and alpha errors grows by
// at most 2 steps a layer, and the last step adds one to the colour, so
// bound = (2 (layers - 1) - 1) * step.
// depth and max select an input, exactly: bound 0. add is exact for integer
// formats (saturation is part of the definition) and rounds once per step for
// float32.
double error_bound_lsb(Operator op, PixelFormat f, int layers) noexcept;

struct FormatChoice {
  PixelFormat format = PixelFormat::rgba32f;
  double bound_lsb = 0;       // error_bound_lsb of that format
  bool meets_budget = false;  // false: even rgba32f exceeds the budget (it is returned anyway)
};
// Tries rgba8 (4 B/px), rgba16 (8 B/px), rgba32f (16 B/px), in that order.
FormatChoice cheapest_format(Operator op, int layers, double budget_lsb) noexcept;

// Mixed precision: sources (and the display) in `source`, partial composites
// between stages in `intermediate`, rounded once at the display. The bound is
// the intermediate chain's (one more layer for float32, whose inputs are
// rounded when widened) plus half a quantum of `source` when they differ.
double mixed_error_bound_lsb(Operator op, PixelFormat source, PixelFormat intermediate,
                             int layers) noexcept;
// The cheapest intermediate at least as wide as `source` whose mixed bound
// meets `budget_lsb` (the source format itself when it does), else the
// widest. `max_bytes_per_pixel` caps the choice (a tile row must fit a packet).
struct IntermediateChoice {
  PixelFormat intermediate = PixelFormat::rgba8;
  double bound_lsb = 0;
  bool meets_budget = false;
};
IntermediateChoice choose_intermediate(Operator op, PixelFormat source, int layers,
                                       double budget_lsb,
                                       std::size_t max_bytes_per_pixel = 16) noexcept;

}  // namespace tw::compositor
