// The names of pixel formats and operators, for messages and reports.
#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

std::string_view format_name(PixelFormat f) noexcept {
  switch (f) {
    case PixelFormat::rgba8:
      return "rgba8";
    case PixelFormat::rgba16:
      return "rgba16";
    case PixelFormat::rgba32f:
      return "rgba32f";
    case PixelFormat::rgb8_z24:
      return "rgb8+z24";
  }
  return "?";
}

std::string_view operator_name(Operator op) noexcept {
  switch (op) {
    case Operator::over:
      return "over";
    case Operator::under:
      return "under";
    case Operator::depth:
      return "depth";
    case Operator::max:
      return "max";
    case Operator::add:
      return "add";
  }
  return "?";
}

}  // namespace tw::compositor
