// Error bounds per operator and format, and the cheapest format for a budget.
#include "tilewire/compositor/precision.hpp"

#include <algorithm>

namespace tw::compositor {

double error_bound_lsb(Operator op, PixelFormat f, int layers) noexcept {
  const double steps = std::max(layers - 1, 0);
  double step = 0;
  switch (f) {
    case PixelFormat::rgba8:
      step = 0.5;
      break;
    case PixelFormat::rgba16:
      step = 0.5 * 255.0 / 65535.0;
      break;
    case PixelFormat::rgba32f:
      step = 2.0 * 0x1p-24 * 255.0;
      break;  // 2 ulp of a value <= 1
  }
  switch (op) {
    case Operator::over:
      return steps * step;
    case Operator::under:
      return steps * 2 * step;  // the alpha's error feeds every later colour
    case Operator::depth:
    case Operator::max:
      return 0;
    case Operator::add:
      return f == PixelFormat::rgba32f ? steps * 0x1p-24 * 255.0 : 0;
  }
  return steps * step;
}

FormatChoice cheapest_format(Operator op, int layers, double budget_lsb) noexcept {
  for (PixelFormat f : {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f}) {
    const double b = error_bound_lsb(op, f, layers);
    if (b <= budget_lsb) return FormatChoice{f, b, true};
  }
  return FormatChoice{PixelFormat::rgba32f, error_bound_lsb(op, PixelFormat::rgba32f, layers),
                      false};
}

}  // namespace tw::compositor
