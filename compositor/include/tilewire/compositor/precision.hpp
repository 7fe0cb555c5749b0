// Scene-driven precision: the cheapest pixel format whose worst-case error
// for a given operator and number of layers stays within a budget.
#pragma once

#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

// Worst-case error, in 8-bit LSB, of compositing `layers` layers (exactly
// representable in the format) with `op`, against the float64 reference.
//
// over/under: each of the layers-1 blending steps rounds once (integer
// formats: at most half a quantum; float32: at most 2 ulp of a value <= 1 for
// one multiply and one add), and an earlier error is only ever scaled by a
// factor (1 - alpha) <= 1, so errors add up at worst:
//   bound = (layers - 1) * step, step = 0.5 * 255 / max for integer formats.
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

}  // namespace tw::compositor
