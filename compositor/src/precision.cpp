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
      break;                     // 2 ulp of a value <= 1
    case PixelFormat::rgb8_z24:  // depth frames only: nothing is blended
      step = 0.5;
      break;
  }
  switch (op) {
    case Operator::over:
      return steps * step;
    case Operator::under:  // the alpha's error feeds every later colour (docs/ACCURACY.md)
      return steps > 0 ? (2 * steps - 1) * step : 0;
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

double mixed_error_bound_lsb(Operator op, PixelFormat source, PixelFormat intermediate,
                             int layers) noexcept {
  if (intermediate == source) return error_bound_lsb(op, source, layers);
  const int chain = intermediate == PixelFormat::rgba32f ? layers + 1 : layers;
  const double narrow = source == PixelFormat::rgba8    ? 0.5
                        : source == PixelFormat::rgba16 ? 0.5 * 255.0 / 65535.0
                                                        : 0.0;
  return error_bound_lsb(op, intermediate, chain) + narrow;
}

IntermediateChoice choose_intermediate(Operator op, PixelFormat source, int layers,
                                       double budget_lsb,
                                       std::size_t max_bytes_per_pixel) noexcept {
  IntermediateChoice best{source, error_bound_lsb(op, source, layers), false};
  for (PixelFormat f : {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f}) {
    if (bytes_per_pixel(f) < bytes_per_pixel(source) ||
        (f != source && bytes_per_pixel(f) > max_bytes_per_pixel))
      continue;
    const double b = mixed_error_bound_lsb(op, source, f, layers);
    if (b <= budget_lsb) return IntermediateChoice{f, b, true};
    best = IntermediateChoice{f, b, false};  // the widest allowed, if none meets the budget
  }
  return best;
}

}  // namespace tw::compositor
